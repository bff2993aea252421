"""The built-in scenes that need ground contact (issue 19, item 7): ``builtin:jump`` and ``builtin:walk``.

Expectations from outside the code that made them: the feet's corners by the rig's forward kinematics
(the scenes' keys come from a side-view two-bone solver of their own), and the ballistic take-off
speed of a flight of T seconds that lands as high as it took off, g T / 2.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from optimo_rt.io.scenes import load_scene
from optimo_rt.model.contacts import detect_schedule, point_positions
from optimo_rt.model.curves import THETA, Channel
from optimo_rt.model.scene import Scene
from optimo_rt.solver.flight import feasibility_lines
from optimo_rt.solver.root_wrench import scene_root_wrench

TAKE_OFF, LANDING = 16.0, 28.0  # the jump's keys either side of its flight


def _stance_heights(scene: Scene, step: float = 0.25) -> tuple[np.ndarray, np.ndarray]:
    """Heights (m) of every contact corner at the frames its schedule holds it on the ground, and
    the horizontal travel (m) of each corner over each of its contact intervals."""
    c = scene.settings.contacts
    heights, travel = [], []
    for k, intervals in enumerate(c.intervals):
        for iv in intervals:
            t = np.arange(iv.start, iv.end + 1e-9, step)
            p = point_positions(scene, (c.points[k],), t)[:, 0]
            heights.append(p[:, 1] - c.ground_height)
            travel.append(float(np.linalg.norm(p[:, [0, 2]] - p[0, [0, 2]], axis=1).max()))
    return np.concatenate(heights), np.array(travel)


def _flight_force(scene: Scene) -> float:
    """Mean residual force in the air, as a fraction of the weight (nodes a frame inside the flight)."""
    w = scene_root_wrench(scene)
    air = (w.times > TAKE_OFF + 1) & (w.times < LANDING - 1)
    return float(np.mean(np.linalg.norm(w.force[air], axis=1)) / w.weight)


def test_the_jump_stands_on_the_ground_takes_off_and_lands() -> None:
    scene = load_scene("builtin:jump")
    assert scene.settings.root == "free" and len(scene.settings.contacts.points) == 8
    heights, travel = _stance_heights(scene)
    assert np.abs(heights).max() < 0.01  # m: neither sinking nor floating while in contact
    assert travel.max() < 0.005  # m: a foot on the ground stays where it is
    c = scene.settings.contacts
    schedule = dict(zip((p.name for p in c.points), c.intervals, strict=True))
    heel, toe = schedule["left_ankle:heel-left"], schedule["left_ankle:toe-left"]
    assert len(heel) == len(toe) == 2  # on the ground before and after the flight
    assert heel[0].start == toe[0].start == scene.min_frame and heel[1].end == toe[1].end == scene.max_frame
    # the heel leaves first, the toe takes off near the take-off key; the toe lands first
    assert heel[0].end < toe[0].end <= TAKE_OFF and LANDING <= toe[1].start < heel[1].start
    assert schedule["right_ankle:toe-right"] == toe  # both feet together
    # the schedule is the keys' own events; detected from the motion, it comes out within a frame
    # and a half of them (the blocked motion rolls its feet a little off the keyed events)
    detected = detect_schedule(scene, c.points)
    for mine, found in zip(c.intervals, detected, strict=True):
        assert len(found) == len(mine)
        for a, b in zip(mine, found, strict=True):
            assert abs(a.start - b.start) <= 1.5 and abs(a.end - b.end) <= 1.5


def test_the_jump_floats_as_keyed_and_its_tangents_alone_make_it_ballistic() -> None:
    scene = load_scene("builtin:jump")
    keyed = _flight_force(scene)
    assert keyed > 0.4  # the keyed arc falls at under 6 m/s^2: nearly half the weight unexplained
    lines = feasibility_lines(scene, scene_root_wrench(scene))
    assert lines and "rise to the apex" in lines[0] and "under gravity" in lines[0]
    # the pelvis leaves and lands at the same height-ish: ballistic, it takes off at g T / 2 upward
    root = scene.rig.joints[0]
    assert root.translation is not None
    height = root.translation[1]
    at = {float(t): k for k, t in enumerate(height.keys[:, 0])}
    flight_s = (LANDING - TAKE_OFF) / scene.fps
    speed = 9.81 * flight_s / 2  # m/s
    keys = height.keys.copy()
    keys[at[TAKE_OFF], THETA] = math.atan(speed / scene.fps)
    keys[at[LANDING], THETA] = math.atan(-speed / scene.fps)
    fixed_root = replace(root, translation=(root.translation[0], Channel(0.0, keys), root.translation[2]))
    fixed = replace(scene, rig=replace(scene.rig, joints=(fixed_root, *scene.rig.joints[1:])))
    assert np.array_equal(fixed.rig.joints[0].translation[1].keys[:, :2], keys[:, :2])  # type: ignore[index]
    assert _flight_force(fixed) < 0.2 * keyed  # two tangents take 80 % of the flight's residual off


def test_the_walk_is_a_cycle_whose_feet_take_turns_on_the_ground() -> None:
    scene = load_scene("builtin:walk")
    assert scene.settings.root == "free" and scene.max_frame - scene.min_frame == 30
    first, last = scene.min_frame, scene.max_frame
    for j in scene.rig.joints:  # the last pose is the first, a stride (1.2 m) on
        for c in j.channels:
            assert c.evaluate(first)[0] == pytest.approx(c.evaluate(last)[0], abs=1e-12), j.name
            assert c.evaluate(first + 1e-6)[1] == pytest.approx(c.evaluate(last - 1e-6)[1], abs=1e-4)
    root = scene.rig.joints[0].translation
    assert root is not None and root[2].evaluate(last)[0] - root[2].evaluate(first)[0] == pytest.approx(1.2)
    heights, travel = _stance_heights(scene)
    assert np.abs(heights).max() < 0.01  # m: the planted feet neither sink nor float
    assert travel.max() < 0.03  # m: as blocked they slide a little (the optimizer's to mend)
    c = scene.settings.contacts
    on = c.active(np.arange(first, last + 1e-9, 0.25))  # (T, 8): left corners first, then right
    left, right = on[:, :4].max(axis=1), on[:, 4:].max(axis=1)
    assert (left + right >= 1).all()  # a walk: always a foot on the ground
    assert (left + right == 1).mean() > 0.5  # mostly one
    assert (right[:20] == 1).all() and (left[64:100] == 1).all()  # right stance from frame 1, left from 16
