"""A scene may hold only what the command line accepts, and exports write names their format can hold."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import pytest

from optimo_rt.cli import main
from optimo_rt.errors import InputError
from optimo_rt.io.bvh import dumps_bvh
from optimo_rt.io.maya_anim import dumps_anim, import_anim, read_anim
from optimo_rt.io.names import export_names
from optimo_rt.io.native import native_from_scene, scene_from_native
from optimo_rt.model.builtin import waving
from optimo_rt.model.scene import Scene

# (option words, where the same setting lives in a scene file, the bad value)
SAME_RULE: list[tuple[list[str], list[str | int], Any]] = [
    (["--torque-weight", "-1"], ["settings", "torque_weight"], -1.0),
    (["--reg", "-0.5"], ["settings", "weights", "regularization"], -0.5),
    (["--joint-reg", "left_elbow=-2"], ["settings", "weights", "joint_regularization", "left_elbow"], -2.0),
    (["--kernel", "5:0"], ["settings", "weights", "kernels"], [{"center": 5.0, "sigma": 0.0}]),
    (["--term", "jerk:-1"], ["settings", "terms"], [{"kind": "jerk", "weight": -1.0}]),
    (["--max-evals", "0"], ["settings", "max_evaluations"], 0),
]


def _doc_with(place: list[str | int], value: Any) -> dict[str, Any]:
    doc = copy.deepcopy(native_from_scene(waving()))
    node = doc
    for key in place[:-1]:
        node = node[key]
    node[place[-1]] = value
    return doc


@pytest.mark.parametrize(("option", "place", "value"), SAME_RULE, ids=[r[0][0] for r in SAME_RULE])
def test_a_scene_file_may_not_hold_what_the_command_line_refuses(
    tmp_path: Path, option: list[str], place: list[str | int], value: Any, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["optimize", "builtin:waving", *option, "-q"]) == 2
    cli_line = capsys.readouterr().err
    assert cli_line.startswith(f"optimo-rt: error: {option[0]}: ") and cli_line.count("\n") == 1
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(_doc_with(place, value)))
    assert main(["optimize", str(path), "-q", "-o", str(tmp_path / "out.json")]) == 2
    line = capsys.readouterr().err
    assert line.startswith(f"optimo-rt: error: {path}: settings.") and line.count("\n") == 1
    assert not (tmp_path / "out.json").exists()


def test_a_negative_torque_weight_names_its_place() -> None:
    with pytest.raises(InputError) as e:
        scene_from_native(_doc_with(["settings", "torque_weight"], -1.0), "w.json")
    assert e.value.place == "settings.torque_weight" and ">= 0" in e.value.message


def _renamed(scene: Scene, names: dict[str, str], blank: bool = False) -> Scene:
    """The scene with joints renamed (IK handles follow), through the native document; ``blank``: with
    no curves at all."""
    doc = native_from_scene(scene)
    for j in doc["joints"]:
        j["parent"] = names.get(j["parent"], j["parent"])
        j["name"] = names.get(j["name"], j["name"])
        if blank:
            j["channels"] = {}
    for h in doc["ik_handles"]:
        h["root"] = names.get(h["root"], h["root"])
        h["end_effector"] = names.get(h["end_effector"], h["end_effector"])
    doc["original"] = None
    doc["settings"]["weights"]["joint_regularization"] = {}
    doc["settings"]["selected"] = []
    return scene_from_native(doc, "renamed")


SPACED = {"left_elbow": "left elbow", "left_shoulder": "left_elbow", "spine": "1 spine{x}"}


def test_anim_export_escapes_names_and_imports_back_onto_the_rig(tmp_path: Path) -> None:
    scene = _renamed(waving(), SPACED)
    text = dumps_anim(scene)
    for line in text.splitlines():  # every anim line is "anim [attr.path attr] NODE a b c;"
        if line.startswith("anim "):
            assert len(line.split()) in (5, 7), line
    written = export_names(scene.owner_names(), "anim")
    assert written["left elbow"] == "left_elbow_2" and written["left_elbow"] == "left_elbow"
    assert written["1 spine{x}"] == "_1_spine_x_"
    path = tmp_path / "spaced.anim"
    path.write_text(text)
    blank = _renamed(waving(), SPACED, blank=True)
    assert not any(c.animated for j in blank.rig.joints for c in j.channels)
    back = import_anim(read_anim(path), blank)  # the escaped names find their joints
    for a, b in zip(scene.rig.joints, back.rig.joints, strict=True):
        for ca, cb in zip(a.channels, b.channels, strict=True):
            assert ca.keys.shape == cb.keys.shape
            assert (abs(ca.keys - cb.keys) < 1e-9).all(), a.name


def test_bvh_export_writes_each_name_as_one_word() -> None:
    scene = _renamed(waving(), SPACED)
    lines = dumps_bvh(scene).splitlines()
    names = [line.split() for line in lines if line.strip().startswith(("ROOT", "JOINT"))]
    assert all(len(words) == 2 for words in names)
    written = [words[1] for words in names]
    assert len(set(written)) == len(written) == len(scene.rig.joints)
    assert "left_elbow_2" in written and "1_spine_x_" in written
