"""The contact bars and the residual strip under the heat band (issue 19, item 6), headless.

Expectations apart from the code under test: pixel positions from the strip's own rectangle and frame
range worked out here, the schedule's hand edits by hand, and the residual in the air from finite
differences of the centre of mass's path (m |c'' - g| / m g).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from imgui_bundle import imgui

from optimo_rt.model.builtin import jump
from optimo_rt.model.centre_of_mass import com_path
from optimo_rt.model.character import capsule_radius
from optimo_rt.model.contacts import ContactInterval, ContactPoint, Contacts
from optimo_rt.ui.contact_bars import MIN_BAR, NEW_BAR, add_bar, move_edge, remove_bar
from optimo_rt.ui.curve_editor import CurveEditorView, gui_curve_editor, residual_tooltip
from optimo_rt.ui.residual_view import residual_strip
from optimo_rt.ui.state import EditorState
from tests.ui.headless import HeadlessImGui

TWO = Contacts(
    (ContactPoint("a", "root", (0, 0, 0)), ContactPoint("b", "root", (0, 0, 0))),
    ((ContactInterval(1, 10), ContactInterval(20, 30)), (ContactInterval(5, 8),)),
)


def test_edges_stop_at_neighbours_the_clip_and_the_shortest_bar() -> None:
    assert move_edge(TWO, 0, 0, "end", 15, 1, 40).intervals[0][0] == ContactInterval(1, 15)
    assert move_edge(TWO, 0, 0, "end", 25, 1, 40).intervals[0][0] == ContactInterval(1, 20 - MIN_BAR)
    assert move_edge(TWO, 0, 1, "start", 2, 1, 40).intervals[0][1] == ContactInterval(10 + MIN_BAR, 30)
    assert move_edge(TWO, 0, 1, "end", 99, 1, 40).intervals[0][1] == ContactInterval(20, 40)
    assert move_edge(TWO, 1, 0, "start", 9, 1, 40).intervals[1][0] == ContactInterval(8 - MIN_BAR, 8)
    assert move_edge(TWO, 0, 0, "start", -5, 1, 40).intervals[0][0] == ContactInterval(1, 10)
    assert move_edge(TWO, 0, 0, "end", 15, 1, 40).intervals[1] == TWO.intervals[1]  # the other lane kept


def test_bars_are_added_in_gaps_and_removed() -> None:
    added = add_bar(TWO, 0, 15.0, 1, 40)
    assert added is not None
    assert added.intervals[0] == (ContactInterval(1, 10), ContactInterval(15 - NEW_BAR / 2, 15 + NEW_BAR / 2),
                                  ContactInterval(20, 30))  # fmt: skip
    squeezed = add_bar(TWO, 0, 11.0, 1, 40)  # the gap 10..20 holds it from 10 + MIN_BAR
    assert squeezed is not None and squeezed.intervals[0][1] == ContactInterval(10 + MIN_BAR, 13)
    assert add_bar(TWO, 0, 5.0, 1, 40) is None  # on a bar
    assert remove_bar(TWO, 0, 0).intervals[0] == (ContactInterval(20, 30),)


class Editor:
    """The curve editor drawn headless on the jump, the frame ending as the app's does (a gesture is
    settled when no item is active)."""

    def __init__(self, gui: HeadlessImGui) -> None:
        self.gui = gui
        self.st = EditorState(jump(), worker="thread")
        self.st.view.selected = {"root"}  # no rotation curves to pick: the strips alone
        self.view = CurveEditorView()
        for _ in range(3):
            gui.frame(self.draw)

    def draw(self) -> None:
        gui_curve_editor(self.st, self.view)
        self.st.end_frame(imgui.is_any_item_active())

    def x_of(self, frame: float) -> float:
        s = self.view.contact_strip
        assert s is not None
        return s.x + (frame - s.t0) * s.w / (s.t1 - s.t0)

    def y_of(self, lane: int) -> float:
        s = self.view.contact_strip
        assert s is not None
        return s.y + (lane + 0.5) * s.h / s.lanes

    @property
    def schedule(self) -> tuple[tuple[ContactInterval, ...], ...]:
        return self.st.document.scene.settings.contacts.intervals


def test_a_bar_edge_drags_adds_and_removes_each_one_undo_step(gui: HeadlessImGui) -> None:
    ed = Editor(gui)
    strip = ed.view.contact_strip
    assert strip is not None and strip.lanes == 8
    before = ed.schedule
    assert before[0] == (ContactInterval(1, 10), ContactInterval(31, 48))  # left heel: the jump's schedule
    # drag the end of the first bar from frame 10 to 13 (snap: whole frames)
    gui.drag(ed.draw, (ed.x_of(10.0), ed.y_of(0)), (ed.x_of(13.0), ed.y_of(0)))
    assert ed.schedule[0][0] == ContactInterval(1, 13) and ed.schedule[1:] == before[1:]
    assert ed.st.document.undo_label() == "move contact edge"
    ed.st.undo()
    assert ed.schedule == before  # the whole drag was one step
    # double-click an empty stretch of lane 0 at frame 20: a bar there
    for _ in range(2):
        gui.click(ed.draw, (ed.x_of(20.0), ed.y_of(0)))
    assert ed.schedule[0] == (ContactInterval(1, 10), ContactInterval(18, 22), ContactInterval(31, 48))
    assert ed.st.document.undo_label() == "add contact"
    # right-click it: gone, one step
    gui.click(ed.draw, (ed.x_of(20.0), ed.y_of(0)), button=1)
    assert ed.schedule == before and ed.st.document.undo_label() == "remove contact"
    ed.st.undo()
    assert len(ed.schedule[0]) == 3
    ed.st.undo()
    assert ed.schedule == before


def test_the_residual_strip_is_the_jump_in_the_air() -> None:
    scene = jump()
    strip = residual_strip(scene)
    assert strip is not None
    air = ~np.isnan(strip.force)
    on_ground = scene.settings.contacts.active(strip.times).max(axis=1) > 0
    assert np.array_equal(air, ~on_ground)  # grey where a contact is scheduled, the residual elsewhere
    # in the air the residual is m |c'' - g| / (m g): by finite differences of the centre of mass
    t = strip.times[air]
    h = 1e-3
    c = [com_path(scene, t + d) for d in (-h, 0.0, h)]
    accel = (c[0] - 2 * c[1] + c[2]) / (h * scene.seconds_per_frame) ** 2
    expected = np.linalg.norm(accel - np.array(scene.settings.gravity), axis=1) / 9.81
    np.testing.assert_allclose(strip.force[air], expected, rtol=1e-3, atol=1e-3)
    assert strip.in_air() > 0.4  # the keyed jump floats (tests/test_builtin_moves.py)


def test_detect_contacts_puts_the_feet_on_the_ground_in_one_step() -> None:
    scene = jump()
    bare = replace(scene, settings=replace(scene.settings, contacts=Contacts()))
    st = EditorState(bare, worker="thread")
    st.detect_contacts()
    found = st.document.scene.settings.contacts
    assert [p.name for p in found.points] == [p.name for p in scene.settings.contacts.points]
    # the jump stands its drawn soles (capsules 3 cm round the foot bone) on y = 0; the default corners
    # are the 10 cm box's, 5 cm below the bone: the ground found is under them (a few mm sink aside)
    sole = capsule_radius(0.13, scene.rig.size())
    assert found.ground_height == pytest.approx(-(0.05 - sole), abs=0.006)
    for mine, detected in zip(scene.settings.contacts.intervals, found.intervals, strict=True):
        assert len(detected) == len(mine)  # the jump's own schedule, within the detection's frame or two
        assert all(abs(a.start - b.start) <= 2 and abs(a.end - b.end) <= 2 for a, b in zip(mine, detected, strict=True))
    assert st.document.undo_label() == "detect contacts" and "8 contact points" in st.message
    st.undo()
    assert st.document.scene.settings.contacts == Contacts()


def test_the_residual_strip_says_what_it_shows() -> None:
    strip = residual_strip(jump())
    assert strip is not None
    assert residual_tooltip(strip, 5.0).endswith("on the ground (the contacts carry what they can)")
    assert "of the weight: in the air nothing can push" in residual_tooltip(strip, 22.0)
    bare = jump()
    bare = replace(bare, settings=replace(bare.settings, contacts=Contacts()))
    none = residual_strip(bare)
    assert none is not None and not np.isnan(none.force).any()  # no contacts: residual everywhere
    assert "no contact points" in residual_tooltip(none, 5.0) and "Detect contacts" in residual_tooltip(none, 5.0)
    assert residual_strip(replace(bare, settings=replace(bare.settings, root="fixed"))) is None
