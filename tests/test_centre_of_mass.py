"""The centre of mass's path and the ballistic arcs drawn in the viewport (issue 19, item 6).

References: MuJoCo's own subtree centre of mass (the residual root wrench's model), and a body keyed
as an exact parabola under the scene's gravity, whose arc from its take-off is its keyed path.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from optimo_rt.model.builtin import jump
from optimo_rt.model.centre_of_mass import ballistic_arcs, com_path, flights
from optimo_rt.model.contacts import ContactInterval, ContactPoint, Contacts
from optimo_rt.render.viewport import ARC_COLOR, COM_PATH_COLOR, CONTACT_COLOR, physics_lines
from optimo_rt.solver.root_wrench import scene_root_wrench
from tests.test_flight import APEX, FPS, _jump


def test_the_path_is_mujocos_centre_of_mass() -> None:
    scene = jump()
    w = scene_root_wrench(scene)
    np.testing.assert_allclose(com_path(scene, w.times), w.com, atol=1e-9)


def test_a_ballistic_flight_follows_its_arc_and_the_floating_jump_leaves_it() -> None:
    rise = float(np.sqrt(2 * APEX / 9.81))
    body = _jump(rise)  # keyed as an exact parabola under g from frame 1 to 1 + 2 rise FPS
    landing = 1 + 2 * rise * FPS
    point = ContactPoint("foot", "body", (0.0, 0.0, 0.0))
    contacts = Contacts((point,), ((ContactInterval(0.0, 1.0), ContactInterval(landing, body.max_frame)),))
    scene = replace(body, settings=replace(body.settings, contacts=contacts))
    assert flights(scene, step=0.25)[0][0] == 1.0
    (arc,) = ballistic_arcs(scene)
    keyed = arc.times <= landing  # (the arc runs on to the first sample after the landing)
    assert np.linalg.norm(arc.keyed - arc.arc, axis=1)[keyed].max() < 1e-6  # m: the path is gravity's arc
    floating = ballistic_arcs(jump())[0]
    assert (floating.take_off, floating.landing) == (16.0, 28.0)
    assert floating.largest_gap() > 0.3  # the keyed jump floats far above its arc by the landing
    lines = physics_lines(com_path(jump(), np.linspace(1, 48, 50)), [floating.arc], np.zeros(3), 0.1)
    colors = {tuple(np.round(r[3:].astype(np.float64), 3)) for r in lines}
    assert tuple(np.round(COM_PATH_COLOR, 3)) in colors and tuple(np.round(ARC_COLOR, 3)) in colors
    assert len(lines) == 2 * (49 + len(floating.arc) - 1 + 3)  # segments: path, arc, the cross's three


def test_the_overlay_marks_the_contact_points_on_the_ground_now() -> None:
    from optimo_rt.ui.viewport_panel import ViewportPanel

    scene = jump()
    panel = ViewportPanel()  # no GL: the overlay is arithmetic
    standing, flying = panel.physics_overlay(scene, 5.0), panel.physics_overlay(scene, 22.0)
    assert standing is not None and flying is not None
    marks = [tuple(np.round(r[3:].astype(np.float64), 3)) for r in standing]
    contact = tuple(np.round(CONTACT_COLOR, 3))
    assert marks.count(contact) == 2 * 3 * 8  # all eight corners down: a cross (3 segments) each
    assert [tuple(np.round(r[3:].astype(np.float64), 3)) for r in flying].count(contact) == 0
    ends = standing[[i for i, m in enumerate(marks) if m == contact], 1]
    assert np.abs(ends).max() < 0.01 + 0.04 * scene.rig.size() / 6  # on the ground, give or take the cross
