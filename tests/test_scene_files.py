from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from optimo_rt.errors import InputError
from optimo_rt.io import atomic
from optimo_rt.io.native import dumps_native
from optimo_rt.io.optimo_json import dumps_optimo
from optimo_rt.io.scenes import load_scene, save_scene
from optimo_rt.model.builtin import BUILTIN
from optimo_rt.model.scene import Kernel, Settings, Weights
from optimo_rt.solver.problem import build_problem


def _channels(scene):  # type: ignore[no-untyped-def]
    return [scene.channel(r) for r in scene.channel_refs()] + [
        c for h in scene.rig.ik_handles for c in h.channels
    ]


def test_optimo_stick_figure_loads_with_26_keys_and_54_parameters(stick_figure_path: Path) -> None:
    scene = load_scene(stick_figure_path)
    assert scene.key_count() == 26
    # 3 per key (OptiMo's 78), less per channel (6) the first key's backward and the last key's forward
    # handle (nothing lies beyond them) and both outer keys' angles (keys 4 and 36 lie inside 1..40: the
    # curve holds beyond them, so an angle there would be a velocity jump)
    assert build_problem(scene).n == 3 * 26 - 6 * 2 - 6 * 2
    assert scene.settings.gravity == (0.0, 0.0, 0.0)  # OptiMo's physics
    assert len(scene.rig.joints) == 18
    assert scene.fps == 24 and scene.min_frame == 1 and scene.max_frame == 40


def test_optimo_import_then_export_is_exact(stick_figure_path: Path) -> None:
    original = json.loads(stick_figure_path.read_text())
    exported = json.loads(dumps_optimo(load_scene(stick_figure_path)))
    assert exported == original  # every key, tangent, offset and constant, as floats bit for bit


@pytest.mark.parametrize("name", sorted(BUILTIN))
def test_every_format_round_trips_keys_and_tangents(tmp_path: Path, name: str) -> None:
    scene = load_scene(f"builtin:{name}")
    for fmt in ("native", "optimo"):
        path = tmp_path / f"{name}.{fmt}.json"
        save_scene(scene, path, fmt)
        back = load_scene(path)
        assert [j.name for j in back.rig.joints] == [j.name for j in scene.rig.joints]
        assert [h.name for h in back.rig.ik_handles] == [h.name for h in scene.rig.ik_handles]
        for a, b in zip(_channels(scene), _channels(back), strict=True):
            assert a.value == b.value
            assert np.array_equal(a.keys, b.keys)


def test_native_keeps_settings(tmp_path: Path) -> None:
    scene = load_scene("builtin:waving")
    settings = Settings(
        weights=Weights(0.5, {"left_elbow": 10.0}, (Kernel(12.0, 2.5),)),
        selected=("left_elbow", "spine"),
        gravity=(0.0, -1.62, 0.0),
        seconds_per_frame=0.02,
        samples_per_frame=2,
        meters_per_unit=0.01,
        max_evaluations=500,
    )
    from dataclasses import replace

    scene = replace(scene, settings=settings)
    path = tmp_path / "s.json"
    save_scene(scene, path)
    assert load_scene(path).settings == settings


def _write(tmp_path: Path, text: str, name: str = "bad.json") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _stick_doc() -> dict:  # type: ignore[type-arg]
    return json.loads(dumps_optimo(load_scene("builtin:waving")))


def _spine(doc: dict) -> dict:  # type: ignore[type-arg]
    return doc["joints"]["children"][0]


@pytest.mark.parametrize(
    ("mutate", "place", "message"),
    [
        (
            lambda d: _spine(d)["rot_z"]["curve"].__setitem__(1, [1, 0, 0, -1, 1]),
            "joints.children[0].rot_z.curve[1]",
            "increase strictly",
        ),
        (
            lambda d: _spine(d)["rot_z"]["curve"][0].__setitem__(3, 2.0),
            "joints.children[0].rot_z.curve[0]",
            "t_b must be negative",
        ),
        (
            lambda d: _spine(d)["rot_z"]["curve"][0].__setitem__(4, -2.0),
            "joints.children[0].rot_z.curve[0]",
            "t_f must be positive",
        ),
        (lambda d: _spine(d)["rot_z"]["curve"][0].pop(), "joints.children[0].rot_z.curve[0]", "5 numbers"),
        (lambda d: _spine(d).pop("rot_y"), "joints.children[0]", "missing field 'rot_y'"),
        (lambda d: d.pop("frames_per_second"), "(top level)", "missing field 'frames_per_second'"),
        (
            lambda d: _spine(d).__setitem__("offset", [0, "up", 0]),
            "joints.children[0].offset[1]",
            "expected a number",
        ),
        (
            lambda d: d.__setitem__(
                "ik_handlers",
                [
                    {
                        "name": "h",
                        "root_name": "nope",
                        "end_effector_name": "head",
                        "pos_x": {"var": 0, "curve": []},
                        "pos_y": {"var": 0, "curve": []},
                        "pos_z": {"var": 0, "curve": []},
                    }
                ],
            ),
            "(top level)",
            "'nope' is not in the rig",
        ),
    ],
)
def test_bad_optimo_scene_names_file_and_place(tmp_path: Path, mutate, place: str, message: str) -> None:  # type: ignore[no-untyped-def]
    doc = _stick_doc()
    mutate(doc)
    path = _write(tmp_path, json.dumps(doc))
    with pytest.raises(InputError) as e:
        load_scene(path)
    assert e.value.source == str(path)
    assert e.value.place == place
    assert message in e.value.message


def test_truncated_and_nan_json(tmp_path: Path) -> None:
    text = dumps_optimo(load_scene("builtin:waving"))
    with pytest.raises(InputError) as e:
        load_scene(_write(tmp_path, text[: len(text) // 2]))
    assert e.value.place.startswith("line ") and "malformed JSON" in e.value.message
    with pytest.raises(InputError) as e:
        load_scene(_write(tmp_path, text.replace('"var": 0.0', '"var": NaN', 1)))
    assert "NaN" in e.value.message
    with pytest.raises(InputError) as e:
        load_scene(_write(tmp_path, "[1, 2]"))
    assert "not a scene" in e.value.message
    with pytest.raises(InputError) as e:
        load_scene(tmp_path / "missing.json")
    assert e.value.message == "no such file"
    with pytest.raises(InputError) as e:
        load_scene("builtin:nope")
    assert "waving" in e.value.message


def test_native_version_from_the_future(tmp_path: Path) -> None:
    doc = json.loads(dumps_native(load_scene("builtin:fox-tail")))
    doc["version"] = 99
    with pytest.raises(InputError) as e:
        load_scene(_write(tmp_path, json.dumps(doc)))
    assert "newer" in e.value.message and e.value.place == "version"
    doc["version"] = 1
    doc["settings"]["weights"]["joint_regularization"] = {"tail_99": 1.0}
    with pytest.raises(InputError) as e:
        load_scene(_write(tmp_path, json.dumps(doc)))
    assert "tail_99" in e.value.message and e.value.place == "settings.weights.joint_regularization"


def test_save_is_atomic(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "scene.json"
    save_scene(load_scene("builtin:fox-tail"), path)
    before = path.read_bytes()

    def broken_replace(src: str, dst: str) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(atomic.os, "replace", broken_replace)
    with pytest.raises(OSError):
        save_scene(load_scene("builtin:waving"), path)
    assert path.read_bytes() == before
    assert os.listdir(tmp_path) == ["scene.json"]  # no temporary file left behind


def test_save_never_overwrites_a_file_in_another_format(tmp_path: Path) -> None:
    from optimo_rt.io.scenes import native_path

    native, optimo = tmp_path / "n.json", tmp_path / "o.json"
    save_scene(load_scene("builtin:waving"), native)
    save_scene(load_scene("builtin:waving"), optimo, "optimo")
    assert native_path(native) == native
    assert native_path(optimo) is None and native_path("builtin:waving") is None
    assert native_path(tmp_path / "missing.json") is None
