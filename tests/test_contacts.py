"""The contact data model (issue 19, item 3): default contact points, the detected schedule, the scene
file's contacts and ``info``.

Expectations are worked out here by hand: the corners of a 10 cm box along a foot bone, its forward
kinematics written out with explicit rotations, and a foot keyed with flat tangents (handles a third
of the gap), whose height on each segment is exactly ``v0 + (v1 - v0) (3 u^2 - 2 u^3)``.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from optimo_rt.cli import main
from optimo_rt.errors import InputError
from optimo_rt.io.native import dumps_native, scene_from_native
from optimo_rt.io.scenes import load_scene
from optimo_rt.model import contacts as model
from optimo_rt.model.contacts import (
    ContactInterval,
    ContactPoint,
    Contacts,
    default_contact_points,
    detect_schedule,
    point_positions,
)
from optimo_rt.model.curves import Channel, auto_tangents
from optimo_rt.model.rig import Joint, Rig
from optimo_rt.model.scene import Scene, Settings, check_scene

FPS = 24.0
LEG = 0.4  # the ankle hangs this far below the leg's joint
FOOT = 0.2  # the foot bone's length, forward (+z)
SIZE = math.hypot(LEG, FOOT)  # the rest pose's bounding-box diagonal: leg (0,0,0), ankle, toe


def _leg(height: Channel, rot_x: Channel | None = None, turn: Channel | None = None) -> Scene:
    """A leg whose joint travels up and down (``height``, its y translation), turned about y by
    ``turn``; an ankle below it tilted by ``rot_x``; a toe forward of the ankle (a leaf)."""
    c = Channel
    leg = Joint("leg", -1, (0.0, 0.0, 0.0), (c(), turn or c(), c()), translation=(c(), height, c()))
    ankle = Joint("ankle", 0, (0.0, -LEG, 0.0), (rot_x or c(), c(), c()))
    toe = Joint("toe", 1, (0.0, 0.0, FOOT), (c(), c(), c()))
    return Scene(Rig((leg, ankle, toe)), 0.0, 40.0, FPS, Settings(root="free"))


def _flat(times: list[float], values: list[float]) -> Channel:
    return Channel(0.0, auto_tangents(times, values, "flat"))


def _rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def test_the_default_points_are_the_ground_side_corners_of_the_foot_box() -> None:
    scene = _leg(Channel(1.0))
    points = default_contact_points(scene)
    half = 0.05  # BONE_WIDTH_M / 2, metres = scene units here
    # the foot runs along +z with the ground below (-y): the face at y = -0.05, left is +x
    expected = {
        "ankle:heel-left": (half, -half, 0.0),
        "ankle:heel-right": (-half, -half, 0.0),
        "ankle:toe-left": (half, -half, FOOT),
        "ankle:toe-right": (-half, -half, FOOT),
    }
    assert {p.name for p in points} == set(expected)
    for p in points:
        assert p.joint == "ankle"
        assert p.offset == pytest.approx(expected[p.name], abs=1e-12)
    # in centimetres the box is still 10 cm wide: 5 units either side
    cm = replace(scene, settings=replace(scene.settings, meters_per_unit=0.01))
    heel = next(p for p in default_contact_points(cm) if p.name == "ankle:heel-left")
    assert heel.offset == pytest.approx((5.0, -5.0, 0.0), abs=1e-12)


def test_a_point_moves_with_its_joint_as_hand_kinematics_say() -> None:
    tilt, turn = 0.3, 0.7
    scene = _leg(Channel(1.0), rot_x=Channel(tilt), turn=Channel(turn))
    points = (ContactPoint("toe-left", "ankle", (0.05, -0.05, FOOT)),)
    got = point_positions(scene, points, np.array([5.0]))[0, 0]
    # world = leg position + Ry(turn) (ankle offset + Rx(tilt) corner)
    hand = np.array([0.0, 1.0, 0.0]) + _ry(turn) @ (np.array([0.0, -LEG, 0.0]) + _rx(tilt) @ [0.05, -0.05, FOOT])
    assert got == pytest.approx(hand, abs=1e-12)


def _resting(rest_from: float, rest_to: float) -> Scene:
    """The sole (0.45 below the leg's joint) comes down from 0.3 m to the ground at ``rest_from``,
    rests there, and rises 0.3 m again by frame 40."""
    sole = LEG + 0.05
    return _leg(_flat([0.0, rest_from, rest_to, 40.0], [0.3 + sole, sole, sole, 0.3 + sole]))


def _first_after(f: object, lo: float, hi: float) -> float:
    """The first frame in [lo, hi] where f holds, by bisection (f changes once there)."""
    assert callable(f)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if f(mid) else (mid, hi)
    return hi


def test_a_foot_resting_from_frame_10_to_30_is_in_contact_exactly_then() -> None:
    scene = _resting(10.0, 30.0)
    points = default_contact_points(scene)
    schedule = detect_schedule(scene, points)
    near, still = model.NEAR * SIZE, model.STILL * SIZE

    # the sole's height and speed by hand: 0.3 (1 - S(u)) coming down over frames 0-10, S = 3u^2 - 2u^3
    def height(t: float) -> float:
        u = t / 10.0 if t < 10 else (t - 30.0) / 10.0 if t > 30 else None
        if u is None:
            return 0.0
        s = 3 * u * u - 2 * u**3
        return 0.3 * (1 - s) if t < 10 else 0.3 * s

    def speed(t: float) -> float:  # m/s
        u = t / 10.0 if t < 10 else (t - 30.0) / 10.0 if t > 30 else None
        return 0.0 if u is None else 0.3 * 6 * u * (1 - u) / 10.0 * FPS

    # it may come into contact from where both thresholds are first met, no earlier; it must leave
    # once either leave threshold is passed after frame 30, no later (one sample's slack either side)
    enters = _first_after(lambda t: height(t) <= near and speed(t) <= still, 5.0, 10.0)
    leaves = _first_after(lambda t: height(t) > model.LEAVE * near or speed(t) > model.LEAVE * still, 30.0, 35.0)
    step = 1.0 / model.SAMPLES_PER_FRAME
    assert 9.8 < enters < 10.0 and 30.0 < leaves < 30.3  # the hysteresis is narrow for this foot
    for intervals in schedule:
        (iv,) = intervals
        assert enters - step <= iv.start <= 10.0 and 30.0 <= iv.end <= leaves + step
        assert iv.start == pytest.approx(10.0, abs=step) and iv.end == pytest.approx(30.0, abs=step)


def test_a_foot_that_slides_touches_nothing_and_a_short_touch_is_dropped() -> None:
    sole = LEG + 0.05
    slide = _leg(Channel(sole))
    c = Channel
    moved = Joint("leg", -1, (0.0, 0.0, 0.0), (c(), c(), c()),
                  translation=(c(0.0, auto_tangents([0.0, 40.0], [0.0, 40.0], "linear")), c(sole), c()))  # fmt: skip
    slide = replace(slide, rig=Rig((moved, *slide.rig.joints[1:])))  # 1 m a frame along x, on the ground
    assert all(s == () for s in detect_schedule(slide, default_contact_points(slide)))
    # down to the ground and straight back up: still for less than MIN_DURATION frames
    tap = _leg(_flat([0.0, 20.0, 40.0], [0.3 + sole, sole, 0.3 + sole]))
    assert all(s == () for s in detect_schedule(tap, default_contact_points(tap)))
    # two rests, two intervals
    two = _leg(_flat([0.0, 5.0, 12.0, 22.0, 28.0, 40.0], [0.3 + sole, sole, sole, 0.3 + sole, sole, sole]))
    for intervals in detect_schedule(two, default_contact_points(two)):
        assert [(round(iv.start), round(iv.end)) for iv in intervals] == [(5, 12), (28, 40)]


def _with_contacts(scene: Scene) -> Scene:
    points = default_contact_points(scene)
    c = Contacts(points, detect_schedule(scene, points), ground_height=0.0, friction=0.6)
    return replace(scene, settings=replace(scene.settings, contacts=c))


def test_contacts_survive_the_scene_file(tmp_path: Path) -> None:
    scene = _with_contacts(_resting(10.0, 30.0))
    back = scene_from_native(json.loads(dumps_native(scene)), "s.json")
    assert back.settings.contacts == scene.settings.contacts
    assert back.settings.contacts.friction == 0.6 and len(back.settings.contacts.points) == 4
    # a scene with none writes none and reads back none
    plain = _resting(10.0, 30.0)
    doc = json.loads(dumps_native(plain))
    assert "contacts" not in doc["settings"]
    assert scene_from_native(doc, "s.json").settings.contacts == Contacts()


@pytest.mark.parametrize(
    ("change", "place", "says"),
    [
        (lambda c: c.update(friction=-0.5), "settings.contacts.friction", "from 0 to 10"),
        (lambda c: c["points"][0].update(joint="knee"), "settings.contacts.points[0].joint", "no joint"),
        (lambda c: c["points"][1].update(name=c["points"][0]["name"]), "settings.contacts.points[1].name",
         "another contact point"),
        (lambda c: c["points"][0].update(schedule=[[10, 20], [15, 30]]), "settings.contacts.points[0].schedule",
         "before interval 0 ends"),
        (lambda c: c["points"][0].update(schedule=[[20, 10]]), "settings.contacts.points[0].schedule",
         "must come before its end"),
        (lambda c: c["points"][0].update(offset=[0, 1]), "settings.contacts.points[0].offset", "expected 3"),
        (lambda c: c.update(ground_height="low"), "settings.contacts.ground_height", "expected a number"),
    ],
)  # fmt: skip
def test_bad_contacts_are_one_line_errors_naming_the_place(change: object, place: str, says: str) -> None:
    doc = json.loads(dumps_native(_with_contacts(_resting(10.0, 30.0))))
    assert callable(change)
    change(doc["settings"]["contacts"])
    with pytest.raises(InputError) as e:
        scene_from_native(doc, "bad.json")
    line = e.value.line()
    assert "\n" not in line and line.startswith(f"bad.json: {place}: ") and says in line


def test_a_scene_made_in_code_is_checked_too() -> None:
    scene = _with_contacts(_resting(10.0, 30.0))
    bad = replace(scene.settings.contacts, friction=float("nan"))
    with pytest.raises(InputError, match="settings: contacts: friction"):
        check_scene(replace(scene, settings=replace(scene.settings, contacts=bad)), "code")
    far = replace(scene.settings.contacts, ground_height=1e9)
    with pytest.raises(InputError, match="ground_height"):
        check_scene(replace(scene, settings=replace(scene.settings, contacts=far)), "code")


def test_the_schedule_says_which_points_push_when() -> None:
    c = Contacts(
        (ContactPoint("a", "ankle", (0, 0, 0)), ContactPoint("b", "ankle", (0, 0, 1))),
        ((ContactInterval(2, 4),), (ContactInterval(3, 5), ContactInterval(7, 8))),
    )
    active = c.active(np.array([1.0, 2.0, 3.5, 4.5, 6.0, 7.5]))
    assert active.tolist() == [[0, 0], [1, 0], [1, 1], [0, 1], [0, 0], [0, 1]]
    assert c.break_frames().tolist() == [2, 3, 4, 5, 7, 8]


def test_info_shows_the_contacts(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "leg.json"
    path.write_text(dumps_native(_with_contacts(_resting(10.0, 30.0))))
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "contacts: 4 points, ground at height 0 units, friction 0.6" in out
    assert "ankle:heel-left (on ankle): touches the ground in frames 10-30" in out
    assert load_scene(path).settings.contacts.friction == 0.6


def test_a_mocap_foot_of_two_bones_gets_its_heel_ball_and_toe_tip() -> None:
    # as CMU's BVH names them: an ankle, its toe, the toe's end site; no joint named "foot"
    c = Channel
    z = (c(), c(), c())
    joints = (Joint("Hips", -1, (0.0, 1.0, 0.0), z), Joint("LeftAnkle", 0, (0.0, -0.9, 0.0), z),
              Joint("LeftToe", 1, (0.0, -0.05, 0.15), z), Joint("LeftToe_end", 2, (0.0, 0.0, 0.05), z))  # fmt: skip
    scene = Scene(Rig(joints), 0.0, 10.0, FPS, Settings(root="free"))
    names = [p.name for p in default_contact_points(scene)]
    assert names == ["LeftAnkle:heel-left", "LeftAnkle:heel-right", "LeftAnkle:toe-left", "LeftAnkle:toe-right",
                     "LeftToe:toe-left", "LeftToe:toe-right"]  # fmt: skip
    # the toe bone lies along +z: its ground side is straight below it, 5 cm
    tip = next(p for p in default_contact_points(scene) if p.name == "LeftToe:toe-left")
    assert tip.joint == "LeftToe" and tip.offset == pytest.approx((0.05, -0.05, 0.05), abs=1e-12)


def test_the_ground_under_a_motion_is_the_lowest_its_corners_come() -> None:
    scene = _resting(10.0, 30.0)  # the sole rests on y = 0 from frame 10 to 30, higher elsewhere
    points = default_contact_points(scene)
    assert model.ground_under(scene, points) == pytest.approx(0.0, abs=1e-12)
    sole = LEG + 0.05
    raised = _leg(_flat([0.0, 10.0, 30.0, 40.0], [0.4 + sole, 0.1 + sole, 0.1 + sole, 0.4 + sole]))
    assert model.ground_under(raised, points) == pytest.approx(0.1, abs=1e-12)  # resting 10 cm up


def test_a_limb_end_as_low_as_the_feet_is_a_foot_and_one_held_high_is_not() -> None:
    c = Channel
    z = (c(), c(), c())
    # a quadruped's front leg ends at the feet's height ("Hand", as the Fox names its front paws); an
    # arm held up does not; a tail's tip hangs halfway
    joints = (Joint("Hips", -1, (0.0, 0.5, 0.0), z), Joint("LeftFoot", 0, (0.1, -0.45, 0.0), z),
              Joint("LeftToe", 1, (0.0, 0.0, 0.1), z), Joint("Chest", 0, (0.0, 0.0, 0.6), z),
              Joint("FrontLeg", 3, (0.1, -0.45, 0.0), z), Joint("Hand", 4, (0.0, -0.04, 0.1), z),
              Joint("Arm", 3, (-0.1, 0.2, 0.0), z), Joint("HighHand", 6, (0.0, 0.3, 0.0), z),
              Joint("TailTip", 0, (0.0, -0.25, -0.3), z))  # fmt: skip
    scene = Scene(Rig(joints), 0.0, 10.0, FPS, Settings(root="free"))
    assert sorted({p.joint for p in default_contact_points(scene)}) == ["FrontLeg", "LeftFoot"]
    # its corners hang below the paw's bone: the ground side at the first frame
    paw = [p for p in default_contact_points(scene) if p.joint == "FrontLeg"]
    assert len(paw) == 4 and all(p.offset[1] < -0.04 for p in paw)
