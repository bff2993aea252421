"""Joint limits, the default that keeps the keyed intent, and the plausibility report (issue 18).

Expectations come from outside the code under test: the anatomical ranges from parsing DeepMind's CMU
humanoid (MJCF) with the standard library, the curves' values from tests/reference.py's own Bezier
evaluation, the keyed extent from the key values by hand.
"""

from __future__ import annotations

import json
import re
import xml.etree.ElementTree as ET
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from optimo_rt.cli import main
from optimo_rt.io.scenes import dumps_scene, load_scene
from optimo_rt.model.builtin import waving
from optimo_rt.model.curves import Channel
from optimo_rt.model.joint_limits import (
    ANATOMY,
    Ball,
    Hinge,
    anatomical_part,
    resolve_limits,
    with_joint_limit,
)
from optimo_rt.model.plausibility import judge
from optimo_rt.model.rig import Joint, JointLimit
from optimo_rt.model.scene import Scene, Weights
from optimo_rt.solver.cost import Evaluator
from optimo_rt.solver.problem import build_problem
from tests.conftest import shared_file
from tests.reference import bezier

FOX_TAIL = ("b_Tail01_012", "b_Tail02_013", "b_Tail03_014")
SOFT = np.radians(0.5)  # a penalty's optimum may rest this close beyond its limit


def _values(channel: Channel, scene: Scene, per_frame: int = 16) -> np.ndarray:
    t = np.linspace(
        scene.min_frame, scene.max_frame, int((scene.max_frame - scene.min_frame) * per_frame) + 1
    )
    return np.asarray(bezier(channel, t)[0])


def _keyed_envelope(channel: Channel) -> tuple[float, float]:
    """By hand: the key values' span and max(20 deg, half the span) on each side."""
    v = channel.keys[:, 1]
    margin = max(np.radians(20.0), (v.max() - v.min()) / 2)
    return float(v.min() - margin), float(v.max() + margin)


def _channel(scene: Scene, label: str) -> Channel:
    joint, axis = label.split(".")
    return scene.rig.joints[scene.rig.index(joint)].channels["xyz".index(axis[-1])]


# --- the anatomical table against its source ---------------------------------------------------------


def test_the_anatomical_table_is_the_cmu_humanoids_ranges() -> None:
    path = shared_file("mjcf/dm_control_humanoid_CMU/humanoid_CMU.xml")
    ranges: dict[str, list[tuple[float, float]]] = {}
    for joint in ET.parse(path).iter("joint"):
        name, text = joint.get("name", ""), joint.get("range")
        if text is None or not re.fullmatch(r"[lr]?\w+r[xyz]", name):
            continue
        body = name[:-2]
        lo, hi = (float(x) for x in text.split())
        ranges.setdefault(body, []).append((lo, hi))
    # the CMU skeleton's "wrist" joint is the forearm's twist (pronation, -180..0), not a wrist's bend
    ranges.pop("lwrist"), ranges.pop("rwrist")
    seen = set()
    for body, rs in ranges.items():
        part = anatomical_part(body)
        assert part is not None, f"no part of the table for the CMU body {body}"
        seen.add(part.name)
        if isinstance(part.limit, Hinge):
            ((lo, hi),) = rs  # one hinge axis
            assert part.limit.flexion == hi
            assert -part.limit.extension <= lo and part.limit.extension <= 10.0
        else:
            assert isinstance(part.limit, Ball)
            assert part.limit.reach == max(max(abs(lo), abs(hi)) for lo, hi in rs), body
    assert seen == {p.name for p in ANATOMY}  # every part of the table has its source in the model


def test_a_keyed_channel_without_a_joint_limit_keeps_its_keyed_extent() -> None:
    scene = waving()
    limits = resolve_limits(scene.rig, scene.min_frame, scene.max_frame)
    elbow = limits.of("right_elbow", 2)
    assert elbow is not None and elbow.source == "anatomy"
    assert (np.degrees(elbow.lo), np.degrees(elbow.hi)) == pytest.approx((-170.0, 10.0))  # flexes negative
    lo, hi = _keyed_envelope(_channel(scene, "right_elbow.rot_z"))
    j = scene.rig.index("right_elbow")
    assert (limits.lo[j, 2], limits.hi[j, 2]) == pytest.approx((max(lo, elbow.lo), min(hi, elbow.hi)))


def test_a_limit_the_original_motion_breaks_widens_with_a_warning_naming_channel_and_frame() -> None:
    scene = waving()
    j = scene.rig.index("right_elbow")
    joint = with_joint_limit(scene.rig.joints[j], 2, JointLimit(np.radians(-10.0), np.radians(10.0)))
    scene = _with_joint(scene, joint)
    t = np.linspace(scene.min_frame, scene.max_frame, int(64 * (scene.max_frame - scene.min_frame)) + 1)
    v = bezier(joint.channels[2], t)[0]
    k = int(np.argmin(v))  # the elbow bends far below -10 deg
    assert v[k] < np.radians(-10.0)
    problem = build_problem(scene)
    warning = next(w for w in problem.warnings if w.startswith("right_elbow.rot_z") and "below its limit" in w)
    found = re.search(r"reaches (-?[\d.]+) deg at frame ([\d.]+)", warning)
    assert found and "widened" in warning and "-10.0 deg" in warning
    assert float(found[1]) == pytest.approx(np.degrees(v[k]), abs=0.2)
    assert float(found[2]) == pytest.approx(t[k], abs=0.2)
    limit = problem.limits.of("right_elbow", 2) if problem.limits is not None else None
    assert limit is not None and limit.widened and v[k] - np.radians(1.0) <= limit.lo < v[k]


# --- the defaults on the waving scene -------------------------------------------------------------


def _optimize(tmp_path: Path, scene: str, *options: str) -> tuple[Scene, dict]:
    out, summary = tmp_path / "out.json", tmp_path / "summary.json"
    assert main(["optimize", scene, "-o", str(out), "--summary-json", str(summary), "-q", *options]) == 0
    return load_scene(str(out)), json.loads(summary.read_text())


def test_waving_with_the_defaults_keeps_right_elbow_inside_its_limits(tmp_path: Path) -> None:
    result, summary = _optimize(tmp_path, "builtin:waving")
    assert summary["algorithm"] == "lm" and summary["weights"]["regularization"] == 0.1
    elbow = _values(_channel(result, "right_elbow.rot_z"), result)
    assert elbow.max() <= np.radians(10.0) + SOFT and elbow.min() >= np.radians(-170.0) - SOFT
    for label in ("right_elbow.rot_z", "left_elbow.rot_z", "right_shoulder.rot_z"):
        lo, hi = _keyed_envelope(_channel(waving(), label))
        v = _values(_channel(result, label), result)
        assert lo - SOFT <= v.min() and v.max() <= hi + SOFT, label
    assert summary["plausibility"]["ok"], summary["plausibility"]["findings"]
    assert summary["cost_after_check"] < 0.5 * summary["cost_before"]  # still a real reduction


def test_the_naive_setting_bends_the_elbow_and_the_report_names_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    result, summary = _optimize(tmp_path, "builtin:waving", "--reg", "0", "--limits", "off")
    elbow = _values(_channel(result, "right_elbow.rot_z"), result)
    assert elbow.max() > np.radians(10.0) + SOFT  # the paper's demonstration: the forearm folds back
    report = summary["plausibility"]
    assert not report["ok"]
    found = [f for f in report["findings"] if f["channel"] == "right_elbow.rot_z" and f["kind"] == "limit"]
    assert found and found[0]["amount"] == pytest.approx(np.degrees(elbow.max()) - 10.0, abs=1.0)
    assert "right_elbow.rot_z" in capsys.readouterr().err  # the CLI warns


def test_joints_optimizes_only_those_joints(tmp_path: Path) -> None:
    result, summary = _optimize(tmp_path, "builtin:waving", "--joints", "right_elbow", "--max-evals", "60")
    start = waving()
    assert summary["joints"] == ["right_elbow"]
    changed = []
    for j0, j1 in zip(start.rig.joints, result.rig.joints, strict=True):
        for c0, c1 in zip(j0.channels, j1.channels, strict=True):
            if c0.animated and not np.array_equal(c0.keys, c1.keys):
                changed.append(j0.name)
    assert changed == ["right_elbow"]


def test_an_unknown_joint_name_is_a_one_line_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["optimize", "builtin:waving", "--joints", "right_elbow,tail"]) != 0
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--joints" in err and "tail" in err and "Traceback" not in err


def test_the_fox_tail_with_the_defaults_neither_spins_nor_leaves_its_limits(tmp_path: Path) -> None:
    fox = shared_file("gltf/Fox/glTF-Binary/Fox.glb")
    reduced = tmp_path / "fox.json"
    assert main(["convert", str(fox), str(reduced), "--reduce-keys", "0.5"]) == 0
    result, summary = _optimize(tmp_path, str(reduced), "--joints", ",".join(FOX_TAIL))
    start = load_scene(str(reduced))
    for name in FOX_TAIL:
        for axis in "xyz":
            c0 = _channel(start, f"{name}.rot_{axis}")
            if not c0.animated:
                continue
            lo, hi = _keyed_envelope(c0)
            v = _values(_channel(result, f"{name}.rot_{axis}"), result)
            assert lo - SOFT <= v.min() and v.max() <= hi + SOFT, f"{name}.rot_{axis}"
            assert np.abs(np.diff(v)).sum() <= np.abs(np.diff(_values(c0, start))).sum() + np.pi
    assert summary["plausibility"]["counts"]["spin"] == 0 and summary["plausibility"]["counts"]["limit"] == 0
    assert summary["cost_after_check"] < summary["cost_before"]


# --- the plausibility report on cases worked by hand ------------------------------------------------


def _with_joint(scene: Scene, joint: Joint) -> Scene:
    j = scene.rig.index(joint.name)
    joints = (*scene.rig.joints[:j], joint, *scene.rig.joints[j + 1 :])
    return replace(scene, rig=replace(scene.rig, joints=joints))


def _bulge(scene: Scene, label: str, slope: float) -> Scene:
    """``label`` as two keys at -0.3 rad over the scene's range, their tangents ``slope`` (rad/frame) up
    out of the first and down into the second, handles a third of the segment."""
    joint, axis = label.split(".")
    old = scene.rig.joints[scene.rig.index(joint)]
    t0, t1 = scene.min_frame, scene.max_frame
    third = (t1 - t0) / 3
    theta = np.arctan(slope)
    keys = np.array(
        [[t0, -0.3, theta, -1.0, third, theta, 0.0], [t1, -0.3, -theta, -third, 1.0, -theta, 0.0]]
    )
    channels = list(old.channels)
    a = "xyz".index(axis[-1])
    channels[a] = replace(channels[a], keys=keys)
    return _with_joint(scene, replace(old, channels=(channels[0], channels[1], channels[2])))


@pytest.mark.parametrize("peak", [0.6, 2.0, 3.2])
def test_the_report_finds_a_limit_break_and_a_spin_where_a_hand_computation_puts_them(peak: float) -> None:
    label = "right_elbow.rot_z"
    scene = waving()
    span = scene.max_frame - scene.min_frame
    # a symmetric Bezier's middle lies 3/4 of its handles' height above its keys: -0.3 + 0.75 h, and
    # h = slope * span / 3; the start: the same keys, flat, inside a limit of -170..10 deg set on the channel
    slope = (peak + 0.3) / 0.75 / (span / 3)
    elbow = scene.rig.joints[scene.rig.index("right_elbow")]
    scene = _with_joint(scene, with_joint_limit(elbow, 2, JointLimit(np.radians(-170.0), np.radians(10.0))))
    start, result = _bulge(scene, label, 0.0), _bulge(scene, label, slope)
    assert _values(_channel(result, label), result).max() == pytest.approx(peak, abs=1e-3)
    report = judge(result, start)
    limit = [f for f in report.findings if f.kind == "limit" and f.channel == label]
    assert len(limit) == 1 and limit[0].amount == pytest.approx(np.degrees(peak) - 10.0, abs=0.1)
    assert limit[0].frame == pytest.approx((scene.min_frame + scene.max_frame) / 2, abs=0.2)
    spins = [f for f in report.findings if f.kind == "spin" and f.channel == label]
    assert bool(spins) == (peak + 0.3 > np.pi)  # the segment spans peak + 0.3: a spin beyond half a turn
    assert label in report.channels() and not report.ok


def test_the_starting_motion_is_plausible_against_itself() -> None:
    for scene in (waving(), load_scene("builtin:fox-tail"), load_scene("builtin:skirt")):
        report = judge(scene, scene)
        assert report.ok, report.summary()


# --- the penalty in the cost --------------------------------------------------------------------------


def test_the_limit_penalty_is_zero_inside_and_its_gradient_matches_differences() -> None:
    scene = waving()
    scene = replace(scene, settings=replace(scene.settings, torque_weight=0.0))
    p = build_problem(scene)
    ev = Evaluator(p, Weights(0.0))
    assert ev.term_names[-1] == "limits" and ev.total(p.x0)[1][-1] == 0.0
    naive = replace(scene, settings=replace(scene.settings, joint_limits=False, keep_keyed_extent=False))
    assert build_problem(naive).limits is None
    rng = np.random.default_rng(3)
    x = p.from_unit(np.clip(rng.normal(size=p.n) * 3.0, p.to_unit(p.lower), p.to_unit(p.upper)))
    total, terms, grad = ev.gradient(x)
    assert terms[-1] > 0 and total == pytest.approx(terms[-1])  # only the limits count here
    for i in np.argsort(-np.abs(grad))[:12]:
        h = 1e-6 * max(1.0, abs(x[i]))
        xp, xm = x.copy(), x.copy()
        xp[i] += h
        xm[i] -= h
        fd = (ev.total(xp)[0] - ev.total(xm)[0]) / (2 * h)
        assert grad[i] == pytest.approx(fd, rel=1e-4, abs=1e-6 * np.abs(grad).max())
    # Levenberg-Marquardt's model: the penalty is a sum of squares, so H's diagonal is positive there
    _, _, g, h_matrix = ev.gauss_newton(x)
    np.testing.assert_allclose(g, grad, rtol=1e-9, atol=1e-12 * np.abs(grad).max())
    assert (np.diag(np.asarray(h_matrix))[np.abs(grad) > 0] > 0).all()


# --- the file ------------------------------------------------------------------------------------------


def test_limits_and_their_switches_are_saved_and_read(tmp_path: Path) -> None:
    scene = waving()
    j = scene.rig.index("left_elbow")
    joint = with_joint_limit(scene.rig.joints[j], 2, JointLimit(-0.5, 2.0))
    scene = _with_joint(scene, joint)
    scene = replace(scene, settings=replace(scene.settings, joint_limits=False, keep_keyed_extent=True))
    path = tmp_path / "s.json"
    path.write_text(dumps_scene(scene, "native"))
    doc = json.loads(path.read_text())
    assert doc["joints"][j]["limits"] == {"rot_z": [-0.5, 2.0]} and doc["settings"]["joint_limits"] is False
    back = load_scene(str(path))
    assert back.rig.joints[j].limits == (None, None, JointLimit(-0.5, 2.0))
    assert not back.settings.joint_limits and back.settings.keep_keyed_extent
    assert back.rig.joints[0].limits is None


@pytest.mark.parametrize(
    ("limits", "needle"),
    [({"rot_q": [0, 1]}, "rot_q"), ({"rot_z": [1, 0]}, "lo < hi"), ({"rot_z": [0]}, "expected 2 numbers")],
)
def test_a_malformed_limit_is_a_one_line_error_naming_the_place(
    tmp_path: Path, limits: dict, needle: str, capsys: pytest.CaptureFixture[str]
) -> None:
    doc = json.loads(dumps_scene(waving(), "native"))
    doc["joints"][3]["limits"] = limits
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    assert main(["info", str(path)]) != 0
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "bad.json" in err and "joints[3]" in err and needle in err


def test_info_lists_each_channels_limit_and_its_source(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["info", "builtin:fox-tail"]) == 0
    out = capsys.readouterr().out
    assert "limits: the optimizer keeps joint limits and keyed extents" in out
    assert re.search(r"tail_\d+\.rot_\w .*keyed extent \+ margin\): no joint limit known", out)
