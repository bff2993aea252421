"""Keyed flights in the animator's words (issue 19, item 5), on jumps built by hand: a rise of h keyed
over T seconds is ballistic when T = sqrt(2 h / g) (0.2258 s for 0.25 m under 9.81 m/s^2)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from optimo_rt.cli import main
from optimo_rt.io.native import dumps_native
from optimo_rt.model.curves import Channel, auto_tangents
from optimo_rt.model.rig import Joint, Rig
from optimo_rt.model.scene import Scene, Settings
from optimo_rt.solver.flight import feasibility_lines, flights
from optimo_rt.solver.root_wrench import scene_root_wrench

FPS = 25.0
APEX = 0.25  # m above take-off


def _arc(rise_s: float) -> Channel:
    """Height from 1 m up APEX and back, each half an exact parabola of ``rise_s`` seconds (handles a
    third of the gap long: time linear in the curve parameter), flat at the apex key."""
    n = rise_s * FPS  # frames
    accel, v0 = -2 * APEX / n**2, 2 * APEX / n  # per frame^2, per frame
    keys = np.array(
        [
            [1.0, 1.0, np.arctan(v0), -n / 3, n / 3],
            [1.0 + n, 1.0 + APEX, 0.0, -n / 3, n / 3],
            [1.0 + 2 * n, 1.0 + v0 * 2 * n + 0.5 * accel * (2 * n) ** 2, np.arctan(-v0), -n / 3, n / 3],
        ]
    )
    return Channel(0.0, keys)


def _jump(rise_s: float, spin: Channel | None = None) -> Scene:
    c = Channel
    body = Joint(
        "body", -1, (0.0, 1.0, 0.0), (c(), spin or c(), c()), translation=(c(0.0), _arc(rise_s), c(0.0))
    )
    rig = Rig((body, Joint("tip", 0, (0.3, 0.4, 0.0), (c(), c(), c()))))
    return Scene(rig, 0.0, 2.0 + 2 * rise_s * FPS, FPS, Settings(root="free"))


def test_a_floating_rise_is_told_in_the_animators_words() -> None:
    scene = _jump(0.40)
    lines = feasibility_lines(scene, scene_root_wrench(scene))
    assert lines[0].startswith(
        "this 0.25 m rise to the apex at frame 11 takes 0.23 s under gravity; keyed 0.40 s"
    )
    assert "move the apex key, or change gravity" in lines[0] and "3.1 m/s^2" in lines[0]  # 2 h / T^2
    assert lines[1].startswith("this 0.25 m fall from the apex to the landing at frame 21 takes 0.23 s")
    assert len(lines) == 2  # no spin


def test_a_ballistic_jump_says_nothing() -> None:
    rise = float(np.sqrt(2 * APEX / 9.81))
    scene = _jump(rise)
    w = scene_root_wrench(scene)
    (flight,) = flights(w, scene.seconds_per_frame, 0.5)
    assert flight.take_off == pytest.approx(1.0, abs=0.01) and flight.landing == pytest.approx(
        1 + 2 * rise * FPS, abs=0.01
    )
    assert flight.rise == pytest.approx(APEX, abs=1e-3) and flight.keyed_rise == pytest.approx(rise, rel=0.01)
    assert feasibility_lines(scene, w) == []
    # in the air the residual is nothing: the arc is gravity's
    airborne = (w.times > 1.5) & (w.times < 1 + 2 * rise * FPS - 0.5)
    assert np.abs(w.force[airborne]).max() < 1e-6 * w.weight


def test_a_spin_that_speeds_up_in_the_air_is_told() -> None:
    rise = float(np.sqrt(2 * APEX / 9.81))
    spin = Channel(0.0, auto_tangents(np.array([1.0, 1 + 2 * rise * FPS]), np.array([0.0, 3.0]), "flat"))
    scene = _jump(rise, spin)
    lines = feasibility_lines(scene, scene_root_wrench(scene))
    assert len(lines) == 1 and lines[0].startswith(
        "the angular momentum turns mid-air between frames 1 and 12"
    )


def test_info_with_the_cost_tells_the_flight(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "jump.json"
    path.write_text(dumps_native(_jump(0.40)))
    assert main(["info", str(path), "--cost"]) == 0
    out = capsys.readouterr().out
    assert "root wrench on body (5 kg, before contacts)" in out
    assert "residual (what the contacts cannot explain)" in out
    assert "flight: this 0.25 m rise to the apex at frame 11 takes 0.23 s under gravity; keyed 0.40 s" in out
