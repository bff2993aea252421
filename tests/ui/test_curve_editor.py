"""The curve editor as an animator drives it: imgui with no window, simulated mouse and keys.

Expectations are derived apart from the code under test: slopes by finite differences of the curve,
scaled times by hand, curve shapes by sampling before and after, view ranges from the pixel geometry.
"""

from __future__ import annotations

import numpy as np
import pytest
from imgui_bundle import imgui

from optimo_rt.model.builtin import waving
from optimo_rt.model.curves import T_B, T_F, THETA
from optimo_rt.model.scene import ChannelRef, Scene
from optimo_rt.ui.curve_editor import CurveEditorView, gui_curve_editor
from optimo_rt.ui.state import EditorState
from tests.conftest import shared_file
from tests.ui.headless import HeadlessImGui

ELBOW = "left_elbow.rot_z"
SHOULDER = "left_shoulder.rot_z"


@pytest.fixture(scope="module")
def fox() -> Scene:
    """The glTF Fox (loaded once: scenes are immutable)."""
    from optimo_rt.io.scenes import load_scene

    return load_scene(shared_file("gltf/Fox/glTF-Binary/Fox.glb"))


class Editor:
    """An editor state with the curve editor drawn headless."""

    def __init__(self, gui: HeadlessImGui, scene: Scene, joints: set[str], heat: bool = True) -> None:
        self.gui = gui
        self.st = EditorState(scene, worker="thread")
        if not heat:  # the Fox's cost band takes seconds of inverse dynamics; those tests are about keys
            self.st.heat_band = lambda: None  # type: ignore[method-assign]
        self.st.view.selected = set(joints)
        self.view = CurveEditorView()
        self.frames(3)

    def draw(self) -> None:
        gui_curve_editor(self.st, self.view)

    def frames(self, n: int = 1) -> None:
        for _ in range(n):
            self.gui.frame(self.draw)

    @property
    def cv(self):  # type: ignore[no-untyped-def]
        return self.st.view.curves

    def ref(self, label: str) -> ChannelRef:
        scene = self.st.document.scene
        return next(r for r in scene.channel_refs() if r.label(scene.rig) == label)

    def keys(self, label: str) -> np.ndarray:
        return self.st.document.scene.channel(self.ref(label)).keys.copy()

    def px(self, label: str, k: int, side: str = "key") -> tuple[float, float]:
        return self.view.pixel_of(label, k, side)

    def drag(self, start: tuple[float, float], end: tuple[float, float], **kw: object) -> None:
        self.gui.drag(self.draw, start, end, **kw)  # type: ignore[arg-type]

    def key(self, key: imgui.Key, mods: tuple[str, ...] = ()) -> None:
        self.gui.key(self.draw, key, mods)

    def empty_spot(self) -> tuple[float, float]:
        r = self.view.rect
        assert r is not None
        return r.x + 5.0, r.y + r.h - 5.0

    def hover(self) -> None:
        """The pointer over the plot (the editor's hotkeys work where the pointer is)."""
        imgui.get_io().add_mouse_pos_event(*self.empty_spot())
        self.frames(1)

    def box(self, a: tuple[float, float], b: tuple[float, float], mods: tuple[str, ...] = ()) -> None:
        self.drag(a, b, mods=mods)


def _with_tangents(scene: Scene, label: str, theta: float, length: float | None = None) -> Scene:
    ref = next(r for r in scene.channel_refs() if r.label(scene.rig) == label)
    keys = scene.channel(ref).keys.copy()
    keys[:, THETA] = theta
    if length is not None:
        keys[:, T_B], keys[:, T_F] = -length, length
    return scene.with_channel(ref, scene.channel(ref).with_keys(keys))


def _slope(scene: Scene, ref: ChannelRef, t: float, h: float = 1e-4) -> tuple[float, float]:
    """The curve's slope just before and just after ``t``, by finite differences of its values."""
    v = scene.channel(ref).evaluate(np.array([t - 2 * h, t - h, t, t + h, t + 2 * h]))[0]
    return (v[2] - v[0]) / (2 * h), (v[4] - v[2]) / (2 * h)


# -- item 1: a key always wins over its handles ------------------------------------------------------
def test_grabbing_a_key_with_short_handles_moves_the_key(gui: HeadlessImGui) -> None:
    scene = _with_tangents(waving(), ELBOW, 0.02, length=0.3)  # short handles, as baked or optimized keys
    ed = Editor(gui, scene, {"left_elbow"})
    ed.cv.all_handles = True  # every key's handles, as the toolbar's "handles" shows them
    ed.cv.frame((14.0, 34.0), None)  # zoomed in: the handles are drawn, a few pixels off their key
    ed.frames(2)
    before = ed.keys(ELBOW)
    kx, ky = ed.px(ELBOW, 3)
    hx, hy = ed.px(ELBOW, 3, "out")
    assert 0 < np.hypot(hx - kx, hy - ky) < 30  # the handle is near the key...
    d = np.array([hx - kx, hy - ky]) / np.hypot(hx - kx, hy - ky)
    press = (kx + 5 * d[0], ky + 5 * d[1])  # ...and the press is between them, nearer the handle's radius
    ed.drag(press, (press[0], press[1] + 40))
    after = ed.keys(ELBOW)
    assert after[3, 1] < before[3, 1]  # the key went down
    assert after[3, THETA] == before[3, THETA]  # the tangent did not turn into a spike
    assert ed.st.document.undo_label() == "move key"


def test_the_fox_rot_x_key_at_frame_31_can_be_grabbed(gui: HeadlessImGui, fox: Scene) -> None:
    ed = Editor(gui, fox, {"b_Head_05"}, heat=False)
    label = "b_Head_05.rot_x"
    k = int(np.argmin(np.abs(ed.keys(label)[:, 0] - 31.0)))
    ed.cv.frame((27.0, 35.0), None)
    ed.frames(2)
    before = ed.keys(label)
    x, y = ed.px(label, k)
    ed.drag((x + 3, y), (x + 3, y - 30))
    after = ed.keys(label)
    assert after[k, 1] > before[k, 1]
    np.testing.assert_array_equal(after[:, 2:], before[:, 2:])  # no tangent changed
    assert after[k, 0] == round(before[k, 0])  # snapped onto the whole frame


def test_the_waving_elbow_key_at_frame_24_after_an_optimization(gui: HeadlessImGui) -> None:
    from optimo_rt.solver.session import SolverOptions

    ed = Editor(gui, waving(), {"left_elbow"})
    ed.st.options = SolverOptions(max_evaluations=150)
    ed.st.optimize()
    assert ed.st.run is not None
    ed.st.run.finished(120)
    ed.st.poll()
    ed.cv.frame((16.0, 32.0), None)
    ed.frames(2)
    before = ed.keys(ELBOW)
    x, y = ed.px(ELBOW, 3)
    assert before[3, 0] == 24.0
    ed.drag((x, y + 4), (x + 60, y + 4))
    after = ed.keys(ELBOW)
    assert after[3, 0] > 24.0 and float(after[3, 0]).is_integer()
    np.testing.assert_array_equal(after[3, THETA], before[3, THETA])


# -- item 7: selection, presets, move/scale, numeric entry, insert, delete, snapping ----------------
def test_box_select_then_flat_changes_only_the_selection_in_one_undo_step(gui: HeadlessImGui) -> None:
    scene = _with_tangents(_with_tangents(waving(), ELBOW, 0.3), SHOULDER, -0.2)
    ed = Editor(gui, scene, {"left_elbow", "left_shoulder"})
    before = {lab: ed.keys(lab) for lab in (ELBOW, SHOULDER)}
    (x2, y2), (x3, y3) = ed.px(ELBOW, 2), ed.px(ELBOW, 3)
    ed.box((x2 - 6, min(y2, y3) - 6), (x3 + 6, max(y2, y3) + 6))
    assert set(ed.cv.keys) == {(ed.ref(ELBOW), 2), (ed.ref(ELBOW), 3)}
    undo_before = ed.st.document.undo_label()
    ed.key(imgui.Key._1)  # flat
    after = {lab: ed.keys(lab) for lab in (ELBOW, SHOULDER)}
    np.testing.assert_array_equal(after[SHOULDER], before[SHOULDER])
    changed = {int(r) for r in np.nonzero(np.any(after[ELBOW] != before[ELBOW], axis=1))[0]}
    assert changed == {2, 3}
    scene = ed.st.document.scene
    for k in (2, 3):
        t = float(after[ELBOW][k, 0])
        left, right = _slope(scene, ed.ref(ELBOW), t)
        assert abs(left) < 1e-3 and abs(right) < 1e-3  # flat on both sides, measured on the curve
    assert ed.st.document.undo_label() == "tangents: flat"
    ed.st.undo()
    assert ed.st.document.undo_label() == undo_before
    np.testing.assert_array_equal(ed.keys(ELBOW), before[ELBOW])


def test_auto_and_linear_presets_from_the_right_click_menu(gui: HeadlessImGui) -> None:
    scene = _with_tangents(waving(), ELBOW, 0.05)
    ed = Editor(gui, scene, {"left_elbow"})
    gui.click(ed.draw, ed.px(ELBOW, 1))  # key 1 (frame 12), on the rise from frame 1 to 18
    gui.click(ed.draw, ed.px(ELBOW, 2), mods=("shift",))  # and key 2 (frame 18), the peak
    gui.click(ed.draw, ed.px(ELBOW, 2), button=1)  # right-click: the key menu
    assert "Auto (smooth)" in ed.view.menu_items
    gui.click(ed.draw, ed.view.menu_items["Auto (smooth)"])
    assert ed.st.document.undo_label() == "tangents: auto"
    keys = ed.keys(ELBOW)
    t, v = keys[:, 0], keys[:, 1]
    scene = ed.st.document.scene
    expect = (v[2] - v[0]) / (t[2] - t[0])  # the slope through the neighbours
    left, right = _slope(scene, ed.ref(ELBOW), float(t[1]))
    assert left == pytest.approx(expect, abs=1e-4) and right == pytest.approx(expect, abs=1e-4)
    left, right = _slope(scene, ed.ref(ELBOW), float(t[2]))
    assert abs(left) < 1e-4 and abs(right) < 1e-4  # a peak stays a peak: no overshoot
    assert keys[0, THETA] == 0.05 and keys[3, THETA] == 0.05  # unselected keys kept theirs
    ed.hover()
    ed.key(imgui.Key._3)  # linear-like: the segment between the two runs nearly straight
    assert ed.st.document.undo_label() == "tangents: linear"
    scene = ed.st.document.scene
    between = np.linspace(t[1], t[2], 21)[2:-2]
    on_curve = scene.channel(ed.ref(ELBOW)).evaluate(between)[0]
    chord = v[1] + (between - t[1]) * (v[2] - v[1]) / (t[2] - t[1])
    assert np.max(np.abs(on_curve - chord)) < 0.1 * abs(v[2] - v[1])


def test_the_optimizer_preset_takes_back_the_runs_tangents(gui: HeadlessImGui) -> None:
    from optimo_rt.solver.session import SolverOptions

    ed = Editor(gui, waving(), {"left_elbow"})
    ed.st.options = SolverOptions(max_evaluations=150)
    ed.st.optimize()
    assert ed.st.run is not None
    ed.st.run.finished(120)
    ed.st.poll()
    optimized = ed.keys(ELBOW)
    ed.frames(2)
    ed.hover()
    ed.key(imgui.Key.a, ("ctrl",))  # every key of the shown curves
    ed.key(imgui.Key._1)
    assert np.all(ed.keys(ELBOW)[:, THETA] == 0.0)
    x, y = ed.px(ELBOW, 2)
    gui.click(ed.draw, (x, y))
    ed.key(imgui.Key._4)
    after = ed.keys(ELBOW)
    np.testing.assert_array_equal(after[2], optimized[2])
    assert after[3, THETA] == 0.0


def test_shift_adds_ctrl_removes_a_click_on_empty_space_clears(gui: HeadlessImGui) -> None:
    ed = Editor(gui, waving(), {"left_elbow", "left_shoulder"})
    e, s = ed.ref(ELBOW), ed.ref(SHOULDER)
    gui.click(ed.draw, ed.px(ELBOW, 1))
    gui.click(ed.draw, ed.px(SHOULDER, 2), mods=("shift",))
    assert set(ed.cv.keys) == {(e, 1), (s, 2)}
    gui.click(ed.draw, ed.px(ELBOW, 1), mods=("ctrl",))
    assert set(ed.cv.keys) == {(s, 2)}
    gui.click(ed.draw, ed.empty_spot())
    assert not ed.cv.keys


def test_moving_a_selection_moves_only_it_and_keeps_keys_in_order(gui: HeadlessImGui) -> None:
    ed = Editor(gui, waving(), {"left_elbow", "left_shoulder", "spine"})
    before = {lab: ed.keys(lab) for lab in (ELBOW, SHOULDER, "spine.rot_z")}
    gui.click(ed.draw, ed.px(ELBOW, 2))
    gui.click(ed.draw, ed.px(SHOULDER, 1), mods=("shift",))
    r = ed.view.rect
    assert r is not None
    per_frame = r.w / (r.t1 - r.t0)
    x, y = ed.px(ELBOW, 2)
    ed.drag((x, y), (x + 2 * per_frame, y))  # two frames later
    after = {lab: ed.keys(lab) for lab in before}
    assert after[ELBOW][2, 0] == before[ELBOW][2, 0] + 2
    assert after[SHOULDER][1, 0] == before[SHOULDER][1, 0] + 2
    for lab in before:  # every other key stays where it was
        rows = [k for k in range(len(before[lab])) if (lab, k) not in {(ELBOW, 2), (SHOULDER, 1)}]
        np.testing.assert_array_equal(after[lab][rows, :2], before[lab][rows, :2])
    assert ed.st.document.undo_label() == "move keys"
    ed.st.undo()
    np.testing.assert_array_equal(ed.keys(ELBOW), before[ELBOW])


def test_a_key_dragged_past_its_neighbour_stops_and_says_so(gui: HeadlessImGui) -> None:
    ed = Editor(gui, waving(), {"left_elbow"})
    x, y = ed.px(ELBOW, 3)
    x_next, _ = ed.px(ELBOW, 4)
    ed.drag((x, y), (x_next + 80, y), steps=6)
    keys = ed.keys(ELBOW)
    assert np.all(np.diff(keys[:, 0]) > 0)
    assert keys[3, 0] == keys[4, 0] - 1  # one whole frame before its neighbour (snapping on)
    assert ed.view.holding(ed.st.document.scene)  # the feedback: the toolbar says so
    assert "keep their order" in ed.st.view.message  # and the status bar


def _toolbar_says_held(ed: Editor, monkeypatch: pytest.MonkeyPatch) -> bool:
    """Whether the curve toolbar draws its "held" note (at the neighbour key) this frame."""
    from optimo_rt.ui import curve_editor

    said: list[str] = []
    real = curve_editor.imgui.text_colored
    with monkeypatch.context() as m:
        m.setattr(curve_editor.imgui, "text_colored", lambda c, t: (said.append(t), real(c, t)))
        ed.frames(1)
    return "held" in said


def test_the_held_note_goes_with_its_document_and_a_tangent_drag_never_says_it(
    gui: HeadlessImGui, monkeypatch: pytest.MonkeyPatch
) -> None:
    ed = Editor(gui, waving(), {"left_elbow"})
    x, y = ed.px(ELBOW, 3)
    x_next, _ = ed.px(ELBOW, 4)
    ed.drag((x, y), (x_next + 80, y), steps=6)  # held at key 4
    assert _toolbar_says_held(ed, monkeypatch)  # said after the drag, while its document stays
    ed.st.undo()
    assert not _toolbar_says_held(ed, monkeypatch)  # the document changed: the note goes
    ed.st.redo()
    ed.st.view.message = ""
    ed.cv.all_handles = True
    ed.frames(2)
    kx, ky = ed.px(ELBOW, 2)
    ed.drag((kx, ky), (kx, ky), steps=1)  # a click on a key: selects it, moves nothing
    hx, hy = ed.px(ELBOW, 2, "out")
    before = ed.keys(ELBOW)
    ed.drag((hx, hy), (hx + 10, hy - 30), steps=4)  # a tangent handle dragged: no key moved
    after = ed.keys(ELBOW)
    assert ed.st.document.undo_label() == "drag tangent" and not np.array_equal(after, before)
    np.testing.assert_array_equal(after[:, :2], before[:, :2])  # no key moved
    assert "keep their order" not in ed.st.view.message
    assert not _toolbar_says_held(ed, monkeypatch)


def test_scaling_a_selection_about_the_current_frame(gui: HeadlessImGui) -> None:
    ed = Editor(gui, waving(), {"left_elbow"})
    before = ed.keys(ELBOW)
    ed.st.view.time = 18.0
    x2, y2 = ed.px(ELBOW, 2)
    x4, y4 = ed.px(ELBOW, 4)
    y3 = ed.px(ELBOW, 3)[1]
    ed.box((x2 - 5, min(y2, y3, y4) - 5), (x4 + 5, max(y2, y3, y4) + 5))  # keys 2, 3, 4 (frames 18, 24, 30)
    assert len(ed.cv.keys) == 3
    ed.key(imgui.Key.r)
    assert ed.cv.tool == "scale"
    r = ed.view.rect
    assert r is not None
    per_frame = r.w / (r.t1 - r.t0)
    ed.drag((x4, y4), (x4 + 3 * per_frame, y4))  # frame 30 to 33: factor (33 - 18) / (30 - 18)
    after = ed.keys(ELBOW)
    factor = 15.0 / 12.0
    for k in (2, 3, 4):
        assert after[k, 0] == round(18.0 + (before[k, 0] - 18.0) * factor)
    np.testing.assert_array_equal(after[[0, 1, 5, 6]], before[[0, 1, 5, 6]])
    assert ed.st.document.undo_label() == "scale keys"


def test_numeric_entry_of_a_keys_frame_and_value_in_degrees(gui: HeadlessImGui) -> None:
    ed = Editor(gui, waving(), {"left_elbow"})
    gui.click(ed.draw, ed.px(ELBOW, 3))
    ed.frames(1)
    a, b = _item_rect(ed, "##value")
    gui.click(ed.draw, ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2))
    gui.key(ed.draw, imgui.Key.a, ("ctrl",))
    gui.type_text(ed.draw, "45")
    assert ed.keys(ELBOW)[3, 1] == pytest.approx(np.pi / 4)  # shown in degrees, stored in radians
    assert ed.st.document.undo_label() == "set key value"
    a, b = _item_rect(ed, "##frame")
    gui.click(ed.draw, ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2))
    gui.key(ed.draw, imgui.Key.a, ("ctrl",))
    gui.type_text(ed.draw, "21")
    assert ed.keys(ELBOW)[3, 0] == 21.0
    assert ed.st.document.undo_label() == "set key frame"


def _item_rect(
    ed: Editor, label: str, widget: str = "input_float"
) -> tuple[tuple[float, float], tuple[float, float]]:
    """Where an input field of the toolbar is, found by drawing with a probe after it."""
    found: dict[str, tuple[tuple[float, float], tuple[float, float]]] = {}
    original = getattr(imgui, widget)

    def probe(name: str, *args: object, **kw: object):  # type: ignore[no-untyped-def]
        out = original(name, *args, **kw)  # type: ignore[arg-type]
        a, b = imgui.get_item_rect_min(), imgui.get_item_rect_max()
        found[name] = ((a.x, a.y), (b.x, b.y))
        return out

    setattr(imgui, widget, probe)
    try:
        ed.frames(1)
    finally:
        setattr(imgui, widget, original)
    return found[label]


def test_insert_keeps_the_curve_and_delete_removes_keys(gui: HeadlessImGui) -> None:
    ed = Editor(gui, waving(), {"left_elbow", "left_shoulder"})
    e = ed.ref(ELBOW)
    times = np.linspace(1, 48, 400)
    before = ed.st.document.scene.channel(e).evaluate(times)[0]
    shoulder = ed.keys(SHOULDER)
    gui.click(ed.draw, ed.px(ELBOW, 1))  # the elbow curve is the selected one
    ed.st.view.time = 15.0
    ed.key(imgui.Key.i)
    keys = ed.keys(ELBOW)
    assert len(keys) == 8 and keys[2, 0] == 15.0
    after = ed.st.document.scene.channel(e).evaluate(times)[0]
    np.testing.assert_allclose(after, before, atol=1e-9)  # the curve keeps its shape
    np.testing.assert_array_equal(ed.keys(SHOULDER), shoulder)  # an unselected curve has no new key
    assert ed.st.document.undo_label() == "insert key"
    assert set(ed.cv.keys) == {(e, 2)}
    ed.key(imgui.Key.delete)
    assert len(ed.keys(ELBOW)) == 7 and 15.0 not in ed.keys(ELBOW)[:, 0]
    assert ed.st.document.undo_label() == "delete key"


def test_snapping_toggles_whole_frames(gui: HeadlessImGui) -> None:
    ed = Editor(gui, waving(), {"left_elbow"})
    r = ed.view.rect
    assert r is not None
    per_frame = r.w / (r.t1 - r.t0)
    x, y = ed.px(ELBOW, 3)
    ed.drag((x, y), (x + 1.4 * per_frame, y))
    assert ed.keys(ELBOW)[3, 0] == 25.0
    ed.cv.snap = False
    ed.frames(1)
    x, y = ed.px(ELBOW, 3)
    ed.drag((x, y), (x + 0.5 * per_frame, y))
    assert ed.keys(ELBOW)[3, 0] == pytest.approx(25.5, abs=0.1)
    assert not float(ed.keys(ELBOW)[3, 0]).is_integer()


def test_the_heat_strip_scrubs_whole_frames_and_sits_above_the_plot(gui: HeadlessImGui) -> None:
    from optimo_rt.ui.timeline import frame_label

    ed = Editor(gui, waving(), {"left_elbow"})
    r = ed.view.rect
    assert r is not None
    top, bottom = ed.view.strip
    assert bottom <= r.y  # the band has its own strip: it hides none of the plot
    x = r.x + (20.3 - r.t0) / (r.t1 - r.t0) * r.w
    ed.drag((x, 0.5 * (top + bottom)), (x + 1, 0.5 * (top + bottom)), steps=1)
    assert ed.st.view.time == 20.0
    assert frame_label(ed.st) == "frame 20"


# -- item 8: navigation ------------------------------------------------------------------------------
def test_left_drag_on_empty_space_box_selects_and_does_not_pan(gui: HeadlessImGui) -> None:
    ed = Editor(gui, waving(), {"left_elbow"})
    span = (ed.cv.t_range, ed.cv.v_range)
    x, y = ed.empty_spot()
    ed.drag((x, y), (x + 200, y - 100))
    assert (ed.cv.t_range, ed.cv.v_range) == span


def test_middle_drag_pans_wheel_zooms_about_the_pointer_even_over_a_key(gui: HeadlessImGui) -> None:
    ed = Editor(gui, waving(), {"left_elbow"})
    r = ed.view.rect
    assert r is not None
    t0 = ed.cv.t_range[0]
    x, y = ed.empty_spot()
    ed.drag((x + 100, y - 50), (x + 200, y - 50), button=2)
    per_px = (r.t1 - r.t0) / r.w
    assert ed.cv.t_range[0] == pytest.approx(t0 - 100 * per_px, rel=1e-6)
    ed.frames(1)
    kx, ky = ed.px(ELBOW, 3)
    t_at, v_at = ed.view.rect.to_plot(kx, ky)  # type: ignore[union-attr]
    before = ed.cv.t_range[1] - ed.cv.t_range[0], ed.cv.v_range[1] - ed.cv.v_range[0]
    gui.wheel(ed.draw, (kx, ky), 1.0)
    after = ed.cv.t_range[1] - ed.cv.t_range[0], ed.cv.v_range[1] - ed.cv.v_range[0]
    assert after[0] < before[0] and after[1] < before[1]
    ed.frames(1)
    r = ed.view.rect
    assert r is not None  # the point under the pointer stays there (to a pixel: the axis labels resize)
    assert r.to_plot(kx, ky) == pytest.approx(
        (t_at, v_at), abs=2 * max(r.frames_per_pixel(), r.values_per_pixel())
    )
    v_span = ed.cv.v_range
    gui.wheel(ed.draw, (kx, ky), 1.0, mods=("ctrl",))  # ctrl+wheel: time only
    assert ed.cv.v_range == v_span
    t_span = ed.cv.t_range
    ed.drag((kx + 30, ky + 30), (kx + 30, ky - 50), button=1, mods=("alt",))  # alt+right: one axis
    assert ed.cv.t_range == t_span and ed.cv.v_range != v_span


def test_f_frames_the_selection_and_a_frames_all(gui: HeadlessImGui) -> None:
    ed = Editor(gui, waving(), {"left_elbow", "left_shoulder"})
    gui.click(ed.draw, ed.px(ELBOW, 2))
    gui.click(ed.draw, ed.px(ELBOW, 3), mods=("shift",))
    ed.key(imgui.Key.f)
    t0, t1 = ed.cv.t_range
    assert t0 < 18 < 24 < t1 and t1 - t0 < 20
    v0, v1 = ed.cv.v_range
    assert v0 < np.degrees(0.4) < np.degrees(1.1) < v1
    ed.key(imgui.Key.a)
    t0, t1 = ed.cv.t_range
    v0, v1 = ed.cv.v_range
    assert t0 < 1 and t1 > 48 and v0 < np.degrees(-1.3) and v1 > np.degrees(1.1)


def test_arrows_step_frames_and_comma_period_step_keys(gui: HeadlessImGui) -> None:
    from optimo_rt.ui.timeline import timeline_shortcuts

    st = EditorState(waving(), worker="thread")
    st.view.selected = {"left_elbow"}
    st.view.time = 13.4

    def draw() -> None:
        timeline_shortcuts(st)

    gui.key(draw, imgui.Key.right_arrow)
    assert st.view.time == 14.0
    gui.key(draw, imgui.Key.left_arrow)
    assert st.view.time == 13.0
    gui.key(draw, imgui.Key.period)
    assert st.view.time == 18.0
    gui.key(draw, imgui.Key.comma)
    gui.key(draw, imgui.Key.comma)
    assert st.view.time == 1.0


# -- item 9: hierarchy, value axis, large rigs -------------------------------------------------------
def test_clicking_a_joint_selects_it_without_collapsing_its_subtree(gui: HeadlessImGui) -> None:
    from optimo_rt.ui.hierarchy import gui_hierarchy

    st = EditorState(waving(), worker="thread")
    rows: dict[str, tuple[float, float]] = {}
    original = imgui.tree_node_ex

    def probe(label: str, flags: int = 0) -> bool:
        opened = bool(original(label, flags))
        a = imgui.get_item_rect_min()
        rows[label.split("##")[0].split("  ")[0]] = (a.x + 40, a.y + 4)  # on the name, past the arrow
        return opened

    def draw() -> None:
        rows.clear()
        gui_hierarchy(st)

    imgui.tree_node_ex = probe  # type: ignore[assignment]
    try:
        for _ in range(3):
            gui.frame(draw)
        assert "left_elbow" in rows
        gui.click(draw, rows["left_shoulder"])
        assert st.view.selected == {"left_shoulder"}
        gui.frame(draw)
        assert "left_elbow" in rows  # the child is still drawn: the subtree stayed open
    finally:
        imgui.tree_node_ex = original  # type: ignore[assignment]


def test_the_value_axis_refits_to_the_selection(gui: HeadlessImGui) -> None:
    ed = Editor(gui, waving(), {"spine"})
    v0, v1 = ed.cv.v_range
    assert v1 - v0 < 20  # spine: a few degrees
    ed.st.view.selected = {"left_shoulder"}
    ed.frames(1)
    v0, v1 = ed.cv.v_range
    assert v0 < np.degrees(-1.3) and v1 > np.degrees(1.1)


def test_the_fox_with_every_joint_draws_keys_with_level_of_detail(gui: HeadlessImGui, fox: Scene) -> None:
    from optimo_rt.ui import curve_lod

    owners = {r.owner_name(fox.rig) for r in fox.channel_refs() if fox.channel(r).animated}
    ed = Editor(gui, fox, owners, heat=False)
    ed.cv.all_handles = True  # every key's handles where they can be told apart
    ed.frames(1)
    assert len(ed.view.curves) == len(ed.st.shown_channels()) > 40
    r = ed.view.rect
    assert r is not None
    ox, _ = r.origin()
    for c in ed.view.curves:
        assert len(c.drawn) > 5
        # told apart: one marker per KEY_MIN_PX column at most (columns counted from frame 0)
        assert np.all(np.diff(np.floor((c.kx[c.drawn] - ox) / curve_lod.KEY_MIN_PX)) > 0)
        assert np.all(np.diff(c.kx[c.drawn]) > 0.5 * curve_lod.KEY_MIN_PX)
        assert len(c.with_handles) == 0  # a key a frame, frames a few pixels apart: no handles
    first = ed.view.curves[0]
    ed.cv.keys.select([(first.ref, 5)])
    ed.frames(1)
    assert ed.view.curves[0].with_handles.tolist() == [5]  # a selected key's always show (issue 22)
    ed.cv.keys.clear()
    ed.cv.frame((20.0, 26.0), None)
    ed.frames(2)
    assert all(len(c.with_handles) > 0 for c in ed.view.curves)  # zoomed in: handles appear


def test_kernels_and_the_time_line_still_drag_and_give_way_to_keys(gui: HeadlessImGui) -> None:
    ed = Editor(gui, waving(), {"left_elbow"})
    ed.st.add_kernel(20.0, 3.0)
    ed.frames(1)
    r = ed.view.rect
    assert r is not None
    per_frame = r.w / (r.t1 - r.t0)
    x = r.x + (20.0 - r.t0) * per_frame
    y = r.y + 0.3 * r.h
    assert ed.view.curves and all(abs(c.ky - y).min() > 10 for c in ed.view.curves)  # no key there
    ed.drag((x, y), (x + 4 * per_frame, y))
    assert ed.st.weights.kernels[0].center == pytest.approx(24.0, abs=0.2)
    ed.st.view.time = 24.0
    ed.frames(1)
    before = ed.keys(ELBOW)
    kx, ky = ed.px(ELBOW, 3)  # the key at frame 24 sits on the time line (and the kernel's centre)
    ed.drag((kx, ky), (kx, ky + 30))
    assert ed.keys(ELBOW)[3, 1] < before[3, 1]  # the key won
    assert ed.st.view.time == 24.0
    ed.st.view.time = 26.0
    ed.frames(1)
    x = r.x + (26.0 - r.t0) * per_frame
    ed.drag((x, r.y + r.h - 8), (x + 3 * per_frame, r.y + r.h - 8))  # the time line, away from keys
    assert ed.st.view.time == 29.0


def test_values_show_in_degrees_or_radians(gui: HeadlessImGui) -> None:
    ed = Editor(gui, waving(), {"left_elbow"})
    r = ed.view.rect
    assert r is not None
    x, y = ed.px(ELBOW, 2)
    assert r.to_plot(x, y)[1] == pytest.approx(np.degrees(1.1), rel=1e-6)
    ed.cv.set_degrees(False, ed.st.shown_channels())
    ed.frames(2)
    r = ed.view.rect
    assert r is not None
    x, y = ed.px(ELBOW, 2)
    assert r.to_plot(x, y)[1] == pytest.approx(1.1, rel=1e-6)
    assert ed.cv.v_range[0] < 0.1 < 1.1 < ed.cv.v_range[1]  # the same stretch of curve stays in view


def test_the_hierarchy_shows_whole_names_of_a_deep_rig(gui: HeadlessImGui, fox: Scene) -> None:
    from optimo_rt.ui.hierarchy import gui_hierarchy

    st = EditorState(fox, worker="thread")
    widths: dict[str, tuple[float, float]] = {}
    original = imgui.tree_node_ex

    def probe(label: str, flags: int = 0) -> bool:
        opened = bool(original(label, flags))
        a, b = imgui.get_item_rect_min(), imgui.get_item_rect_max()
        name = label.split("##")[0]
        widths[name] = (b.x - a.x, imgui.calc_text_size(name).x + imgui.get_tree_node_to_label_spacing())
        return opened

    imgui.tree_node_ex = probe  # type: ignore[assignment]
    try:

        def narrow() -> None:  # the docked panel's width at 1280x720
            imgui.begin_child("##panel", imgui.ImVec2(240, 600))
            gui_hierarchy(st)
            imgui.end_child()

        for _ in range(3):
            gui.frame(narrow)
    finally:
        imgui.tree_node_ex = original  # type: ignore[assignment]
    assert len(widths) == len(fox.rig.joints)
    for name, (room, text) in widths.items():
        assert room >= text, name  # the row holds the whole name (the table scrolls sideways if need be)


# -- tester's defects: the rubber band, selected keys, kernels and snap, several keys' fields ---------
def _drawn_vertices(color: tuple[float, float, float, float]) -> np.ndarray:
    """The positions of every vertex of the last rendered frame drawn in ``color``."""
    want = imgui.get_color_u32(imgui.ImVec4(*color))
    out = []
    for cl in imgui.get_draw_data().cmd_lists:
        vb = cl.vtx_buffer
        for i in range(vb.size()):
            if vb[i].col == want:
                out.append((vb[i].pos.x, vb[i].pos.y))
    return np.array(out).reshape(-1, 2)


@pytest.mark.parametrize("way", [(1, 1), (1, -1), (-1, 1), (-1, -1)])
def test_the_box_is_drawn_while_dragging_whichever_way(gui: HeadlessImGui, way: tuple[int, int]) -> None:
    from optimo_rt.ui.curve_editor import BOX_FILL

    ed = Editor(gui, waving(), {"left_elbow"})
    r = ed.view.rect
    assert r is not None
    a = (r.x + r.w / 2, r.y + r.h / 2)
    b = (a[0] + way[0] * 80.0, a[1] + way[1] * 60.0)
    io = imgui.get_io()
    io.add_mouse_pos_event(*a)
    ed.frames(1)
    io.add_mouse_button_event(0, True)
    ed.frames(1)
    for f in (0.5, 1.0):
        io.add_mouse_pos_event(a[0] + (b[0] - a[0]) * f, a[1] + (b[1] - a[1]) * f)
        ed.frames(1)
    v = _drawn_vertices(BOX_FILL)  # the button is still down: the band is on screen now
    assert len(v) >= 4
    np.testing.assert_allclose(v.min(axis=0), (min(a[0], b[0]), min(a[1], b[1])), atol=1.0)
    np.testing.assert_allclose(v.max(axis=0), (max(a[0], b[0]), max(a[1], b[1])), atol=1.0)
    io.add_mouse_button_event(0, False)
    ed.frames(2)
    assert len(_drawn_vertices(BOX_FILL)) == 0  # and gone once released


def test_a_selected_key_stands_out_and_alone_shows_its_handles(gui: HeadlessImGui) -> None:
    from optimo_rt.ui.curve_editor import SELECTED
    from optimo_rt.ui.curve_view import curve_colors

    assert SELECTED not in curve_colors(list(waving().channel_refs()))
    ed = Editor(gui, waving(), {"left_elbow"})
    ed.cv.frame((14.0, 34.0), None)  # zoomed in: handles could be told apart from their keys
    ed.frames(2)
    (c,) = ed.view.curves
    assert len(c.with_handles) == 0  # nothing selected: no handles cluttering the curves
    gui.click(ed.draw, ed.px(ELBOW, 3))
    ed.frames(1)
    (c,) = ed.view.curves
    assert c.with_handles.tolist() == [3]  # the selected key's handles only
    kx, ky = ed.px(ELBOW, 3)
    white = _drawn_vertices(SELECTED)
    assert len(white) >= 4
    assert np.all(np.hypot(white[:, 0] - kx, white[:, 1] - ky) < 12)  # on the selected key only...
    extent = white.max(axis=0) - white.min(axis=0)
    assert extent.min() >= 1.3 * 2 * 3.5  # ...and larger than a plain key (a disc of radius 3.5 px)
    ed.cv.all_handles = True  # the toolbar's "all handles"
    ed.frames(1)
    (c,) = ed.view.curves
    assert set(c.with_handles.tolist()) > {3}


def test_the_hierarchy_keeps_every_weight_in_view_beside_long_names(gui: HeadlessImGui, fox: Scene) -> None:
    from optimo_rt.ui.hierarchy import gui_hierarchy

    st = EditorState(fox, worker="thread")
    sliders: dict[str, tuple[float, float]] = {}
    panel: list[tuple[float, float]] = []
    original = imgui.slider_float

    def probe(label: str, *args: object, **kw: object):  # type: ignore[no-untyped-def]
        out = original(label, *args, **kw)  # type: ignore[arg-type]
        sliders[label] = (imgui.get_item_rect_min().x, imgui.get_item_rect_max().x)
        return out

    imgui.slider_float = probe  # type: ignore[assignment]
    try:

        def narrow() -> None:  # the docked panel's width at 1280x720
            imgui.begin_child("##panel", imgui.ImVec2(240, 600))
            panel[:] = [(imgui.get_window_pos().x, imgui.get_window_pos().x + imgui.get_window_width())]
            gui_hierarchy(st)
            imgui.end_child()

        for _ in range(3):
            gui.frame(narrow)
    finally:
        imgui.slider_float = original  # type: ignore[assignment]
    animated = {r.owner_name(fox.rig) for r in fox.channel_refs() if fox.channel(r).animated}
    assert {k.removeprefix("##reg_") for k in sliders} == animated  # a weight for every animated joint
    left, right = panel[0]
    for label, (a, b) in sliders.items():
        assert left <= a and b <= right, label  # the whole slider inside the panel
        assert b - a >= 40.0, label  # wide enough to read and drag


@pytest.mark.parametrize("snap", [True, False])
def test_a_kernel_moved_by_its_centre_snaps_and_leaves_the_time_line(gui: HeadlessImGui, snap: bool) -> None:
    from optimo_rt.ui.curve_editor import KERNEL_GRAB_AT

    ed = Editor(gui, waving(), {"left_elbow"}, heat=False)
    ed.cv.snap = snap
    ed.st.view.time = 20.0
    ed.st.add_kernel(20.0, 3.0)  # a new kernel: its centre line on the time cursor
    ed.frames(1)
    r = ed.view.rect
    assert r is not None
    per_frame = r.w / (r.t1 - r.t0)
    x = r.x + (20.0 - r.t0) * per_frame
    y = r.y + (1.0 - KERNEL_GRAB_AT) * r.h  # the centre's grab point
    assert all(np.hypot(c.kx - x, c.ky - y).min() > 12 for c in ed.view.curves)  # no key there
    ed.drag((x, y), (x + 4.4 * per_frame, y))
    center = ed.st.weights.kernels[0].center
    if snap:
        assert center == 24.0  # whole frames, as keys and the time cursor
    else:
        assert center == pytest.approx(24.4, abs=0.15)
    assert ed.st.view.time == 20.0  # the time cursor stayed


def test_several_keys_show_mixed_fields_and_take_a_value_together(gui: HeadlessImGui) -> None:
    from optimo_rt.ui.curve_editor import MIXED

    ed = Editor(gui, waving(), {"left_elbow", "left_shoulder"})
    (x2, y2), (x3, y3) = ed.px(ELBOW, 2), ed.px(ELBOW, 3)
    ed.box((x2 - 6, min(y2, y3) - 6), (x3 + 6, max(y2, y3) + 6))
    assert set(ed.cv.keys) == {(ed.ref(ELBOW), 2), (ed.ref(ELBOW), 3)}
    before = ed.keys(ELBOW)
    assert before[2, 1] != before[3, 1] and before[2, 0] != before[3, 0]
    shown: dict[str, tuple[str, str]] = {}
    original = imgui.input_text_with_hint

    def probe(label: str, hint: str, text: str, *args: object):  # type: ignore[no-untyped-def]
        shown[label] = (hint, text)
        return original(label, hint, text, *args)  # type: ignore[arg-type]

    imgui.input_text_with_hint = probe  # type: ignore[assignment]
    try:
        ed.frames(1)
    finally:
        imgui.input_text_with_hint = original  # type: ignore[assignment]
    assert shown == {"##frame": (MIXED, ""), "##value": (MIXED, "")}  # no one key's numbers shown
    a, b = _item_rect(ed, "##value", "input_text_with_hint")
    gui.click(ed.draw, ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2))
    gui.type_text(ed.draw, "45")
    after = ed.keys(ELBOW)
    np.testing.assert_allclose(after[[2, 3], 1], np.pi / 4)  # both keys, degrees shown, radians stored
    np.testing.assert_array_equal(np.delete(after, [2, 3], axis=0), np.delete(before, [2, 3], axis=0))
    assert ed.st.document.undo_label() == "set key value"
    a, b = _item_rect(ed, "##frame", "input_text_with_hint")  # the values agree now, the frames do not
    gui.click(ed.draw, ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2))
    gui.type_text(ed.draw, "21")
    np.testing.assert_array_equal(ed.keys(ELBOW)[:, 0], before[:, 0])  # two keys of one curve: refused
    assert "cannot share a frame" in ed.st.view.message
    assert ed.st.document.undo_label() == "set key value"


def test_a_frame_entered_for_keys_of_several_curves_moves_each(gui: HeadlessImGui) -> None:
    ed = Editor(gui, waving(), {"left_elbow", "left_shoulder"})
    gui.click(ed.draw, ed.px(ELBOW, 1))  # frame 12
    gui.click(ed.draw, ed.px(SHOULDER, 2), mods=("shift",))  # frame 36
    assert set(ed.cv.keys) == {(ed.ref(ELBOW), 1), (ed.ref(SHOULDER), 2)}
    elbow, shoulder = ed.keys(ELBOW), ed.keys(SHOULDER)
    a, b = _item_rect(ed, "##frame", "input_text_with_hint")  # 12 and 36: mixed
    gui.click(ed.draw, ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2))
    gui.type_text(ed.draw, "15")
    assert ed.keys(ELBOW)[1, 0] == 15.0 and ed.keys(SHOULDER)[2, 0] == 15.0
    # values and tangent angles stay (handles may shorten to fit the new spacing, as in a drag)
    np.testing.assert_array_equal(ed.keys(ELBOW)[:, 1:3], elbow[:, 1:3])
    np.testing.assert_array_equal(ed.keys(SHOULDER)[:, 1:3], shoulder[:, 1:3])
    assert ed.st.document.undo_label() == "set key frames"
    ed.st.undo()
    np.testing.assert_array_equal(ed.keys(ELBOW), elbow)  # one undo step for both
    np.testing.assert_array_equal(ed.keys(SHOULDER), shoulder)


# -- issue 22 item 2: curves told apart on a big rig ---------------------------------------------------
def test_curves_are_coloured_by_axis_and_one_axis_curves_differ() -> None:
    from optimo_rt.ui.curve_view import curve_colors

    refs = list(waving().channel_refs())
    colors = curve_colors(refs)
    for ref, (r, g, b, _) in zip(refs, colors, strict=True):
        assert int(np.argmax([r, g, b])) == ref.axis  # X red, Y green, Z blue
    z = [c for ref, c in zip(refs, colors, strict=True) if ref.axis == 2][:5]
    assert len(set(z)) == len(z) == 5  # five joints' Z curves: five colours


def _on_the_line(ed: Editor, label: str, t: float) -> tuple[float, float]:
    """The pixel of a curve's line at frame ``t`` (its value sampled here, not read from the editor)."""
    rect = ed.view.rect
    assert rect is not None
    value = float(ed.st.document.scene.channel(ed.ref(label)).evaluate(np.array([t]))[0][0])
    px, py = rect.to_px(np.array([t]), np.array([np.degrees(value)]))
    return float(px[0]), float(py[0])


def test_hovering_a_curve_names_it_and_clicking_it_selects_its_keys(gui: HeadlessImGui) -> None:
    from tests.ui.driver import Items

    ed = Editor(gui, waving(), {"left_elbow", "left_shoulder"})
    keys = ed.keys(ELBOW)
    t = 0.5 * (keys[1, 0] + keys[2, 0])  # between two keys: on the line, away from keys and handles
    at = _on_the_line(ed, ELBOW, t)
    with Items() as items:
        imgui.get_io().add_mouse_pos_event(*at)
        ed.frames(2)
    assert ELBOW in items.texts  # the tooltip names the curve under the pointer
    gui.click(ed.draw, at)
    ed.frames(1)
    assert ed.cv.keys.indices() == {ed.ref(ELBOW): list(range(len(keys)))}  # that curve's keys, alone
