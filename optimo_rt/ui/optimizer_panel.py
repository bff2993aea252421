"""The optimizer panel: Optimize, Stop, Adopt, Revert; the global regularization slider (steers a
running run live while dragged); kernels; cost against evaluation; the scrub slider over the iterate history;
status, evaluations, elapsed time and each cost term. UI thread only."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from imgui_bundle import imgui, implot

from optimo_rt.model.scene import Kernel
from optimo_rt.model.terms import TermSpec
from optimo_rt.solver.session import CHECK_REFINE, CHECK_WARNING, SessionStatus
from optimo_rt.solver.vocabulary import SessionState
from optimo_rt.ui.algorithm_choice import gui_algorithm_combo, gui_algorithm_ran
from optimo_rt.ui.curve_view import unit_scale
from optimo_rt.ui.plausibility_view import gui_plausibility
from optimo_rt.ui.regularization_view import (
    gui_limit_switches,
    gui_regularization_note,
    mark_default,
    regularization_format,
)
from optimo_rt.ui.run_view import OptimizerRun
from optimo_rt.ui.state import EditorState
from optimo_rt.ui.text_fit import checkbox_wrapped, wrapped_colored, wrapped_disabled

MAX_REGULARIZATION = 10.0
GENERATIONS_NOTE = (
    "a line marks where a generation begins: its costs are of another objective (the weights changed)"
)


def gui_optimizer_panel(state: EditorState) -> None:
    run = state.run
    st = run.status() if run is not None else None
    running = state.runs.running()
    # Optimize keeps its place, disabled while a run runs (Restart is under the progress bar, away from
    # Stop: a click a few pixels off Stop must not start the run over)
    imgui.begin_disabled(running)
    optimize = imgui.button("Optimize")
    imgui.end_disabled()
    if optimize:
        state.optimize()
    imgui.same_line()
    imgui.begin_disabled(not state.runs.can_stop())
    stop = imgui.button("Stop")
    if stop:
        state.stop_optimization()
    imgui.end_disabled()
    imgui.same_line()
    imgui.begin_disabled(run is None)
    adopt = imgui.button("Adopt")
    if adopt:
        state.adopt()
    imgui.same_line()
    revert = imgui.button("Revert")
    if revert:
        state.revert()
    imgui.end_disabled()
    _revert_prompt(state)

    gui_algorithm_combo(state)  # Auto (the default), BOBYQA one click away
    imgui.separator_text("regularization")
    imgui.set_next_item_width(-1)
    changed, reg = imgui.slider_float(
        "##reg",
        state.weights.regularization,
        0.0,
        MAX_REGULARIZATION,
        regularization_format(state.weights.regularization),
        imgui.SliderFlags_.logarithmic,
    )
    released = imgui.is_item_deactivated()
    mark_default(MAX_REGULARIZATION)
    if changed:  # the drag changes the document (and steers a running run); its release is one undo step
        state.set_weights(replace(state.weights, regularization=float(reg)), live=True)
    if released:
        state.end_gesture()
    gui_regularization_note(state)
    gui_limit_switches(state)

    imgui.separator_text("time-varying weight")
    live_label = "re-optimize while a kernel moves (during a run)"
    _, state.view.live_kernels = checkbox_wrapped(live_label, state.view.live_kernels)
    kernels = list(state.weights.kernels)
    for k, kern in enumerate(kernels):
        # the remove button first, then the two fields share what the panel leaves (their names inside
        # them): the row fits any panel width, as the cost terms' rows do
        remove = imgui.small_button(f"x##k{k}")
        if remove:
            state.remove_kernel(k)
            break
        imgui.same_line()
        field = max((imgui.get_content_region_avail().x - imgui.get_style().item_spacing.x) / 2, 1.0)
        imgui.set_next_item_width(field)
        c_changed, c = imgui.drag_float(f"##centre{k}", kern.center, 0.1, 0.0, 0.0, "centre %.1f")
        c_released = imgui.is_item_deactivated()
        imgui.set_item_tooltip("the kernel's centre frame (drag, or Ctrl+click to type)")
        imgui.same_line()
        imgui.set_next_item_width(-1)
        s_changed, s = imgui.drag_float(f"##sigma{k}", kern.sigma, 0.05, 0.25, 100.0, "sigma %.2f")
        s_released = imgui.is_item_deactivated()
        imgui.set_item_tooltip("the kernel's width in frames (its standard deviation)")
        if c_changed or s_changed:
            kernels[k] = Kernel(float(c), float(max(s, 0.25)))
            state.set_weights(replace(state.weights, kernels=tuple(kernels)), live=state.view.live_kernels)
        if c_released or s_released:
            state.end_gesture()
    add = imgui.small_button("+ kernel at the current frame")
    if add:
        state.add_kernel(state.view.time)

    _gui_terms(state)

    imgui.separator_text("iterates")
    if run is None or st is None:
        if state.runs.failure:  # the last run could not run: why, and what to do
            imgui.text_colored(imgui.ImVec4(1.0, 0.4, 0.4, 1.0), "optimization failed:")
            imgui.text_wrapped(state.runs.failure)
        else:
            imgui.text_disabled("no optimization yet")
        _cost_now(state)
        gui_plausibility(state)  # a reopened result: against the original motion it keeps
        return
    _gui_progress(state, run, st)
    history = run.history
    if history is None:
        return
    runs = state.runs
    shown_index = runs.shown_index()
    idx, totals = history.totals(best_only=False)
    if len(idx) > 1 and implot.begin_plot(
        "##cost", imgui.ImVec2(-1, 110), implot.Flags_.no_legend | implot.Flags_.no_title
    ):
        implot.setup_axes("evaluation", "cost", implot.AxisFlags_.auto_fit, implot.AxisFlags_.auto_fit)
        implot.setup_axis_scale(implot.ImAxis_.y1, implot.Scale_.log10)  # early probes cost far more
        finite = np.isfinite(totals)
        implot.plot_line("probes", idx[finite].astype(np.float64), totals[finite])
        bidx, btot = history.totals(best_only=True)
        if len(bidx):
            implot.plot_stairs("best", bidx.astype(np.float64), btot)
        if shown_index is not None:  # the iterate on screen (previewed or adopted)
            marker = implot.Spec(line_color=imgui.ImVec4(1.0, 0.85, 0.2, 1.0), line_weight=2.0)
            implot.plot_inf_lines("shown", np.array([float(shown_index)]), marker)
        _generation_marks(history.generation_starts())
        implot.end_plot()
        if st.generation > 0:
            wrapped_disabled(GENERATIONS_NOTE)
    _, runs.all_probes = checkbox_wrapped("every probe (not only the best so far)", runs.all_probes)
    indices = run.iterate_indices(runs.all_probes)
    if len(indices):
        pos = runs.slider_position(indices)
        live_width = imgui.calc_text_size("live").x + 2 * imgui.get_style().frame_padding.x
        imgui.set_next_item_width(-(live_width + imgui.get_style().item_spacing.x))
        changed, pos = imgui.slider_int("##scrub", pos, 0, len(indices) - 1, f"iterate {indices[pos]}")
        if changed:  # a preview: a running run goes on, its result waits for "live" or Adopt
            state.preview(int(pos))
        imgui.same_line()
        imgui.begin_disabled(runs.scrub is None)
        if imgui.small_button("live"):
            state.preview(None)
        imgui.end_disabled()
    note = runs.document_note()
    if note is not None:  # the document against the run: what the run made of it, or edited since
        imgui.text_wrapped(note)
        if not runs.holds_result():
            _cost_now(state)  # edited or steered since (or no iterate taken): the motion's own figure
    elif runs.scrub is not None and shown_index is not None:
        try:
            it = run.iterate(shown_index)
            imgui.text_wrapped(f"previewing iterate {it.index}: cost {it.total:.5g}")
        except KeyError:
            pass
    if not np.isfinite(st.best_total):
        return  # nothing evaluated yet: no figure to give
    imgui.text_wrapped(f"the run's best cost {st.best_total:.5g}")
    for name, value in zip(run.session.term_names if run.session else (), st.best_terms, strict=False):
        imgui.text(f"  {name:7s} {value:.5g}")
    gui_plausibility(state)  # would an animator keep it; which algorithm ran and why
    gui_algorithm_ran(run)


def _cost_now(state: EditorState) -> None:
    """The cost of the document's motion as it is now (the heat band's evaluation of it)."""
    band = state.heat_band()
    if band is not None and np.isfinite(band.total):
        imgui.text_wrapped(f"the motion as it is now: cost {band.total:.5g}")


def _generation_marks(starts: tuple[np.ndarray, np.ndarray]) -> None:
    """A vertical line and "gen N" where each generation begins (the weights changed: a new objective,
    so the cost may step up or down there without the motion getting worse or better)."""
    index, generation = starts
    if not len(index):
        return
    mark = implot.Spec(line_color=imgui.ImVec4(0.7, 0.7, 0.75, 0.9), line_weight=1.0)
    implot.plot_inf_lines("generation", index.astype(np.float64), mark)
    top = implot.get_plot_limits().y.max
    for i, g in zip(index, generation, strict=True):
        implot.plot_text(f"gen {g}", float(i), top, imgui.ImVec2(18.0, 8.0))
    if implot.is_plot_hovered():
        imgui.set_tooltip(GENERATIONS_NOTE)


def _revert_prompt(state: EditorState) -> None:
    """Revert met keys whose handles the run changed and the animator edited since: ask what to do."""
    plan = state.runs.pending_revert
    if plan is None:
        return
    title = "Revert optimization"
    if not imgui.is_popup_open(title):
        imgui.open_popup(title)
    if not imgui.begin_popup_modal(title, None, imgui.WindowFlags_.always_auto_resize)[0]:
        return
    rig = state.document.scene.rig
    imgui.text(
        f"You edited {len(plan.conflicts)} key(s) by hand since the run, whose handles it had changed:"
    )
    for ref, k in plan.conflicts[:8]:
        imgui.bullet_text(f"{ref.label(rig)}, key {k + 1}")
    if len(plan.conflicts) > 8:
        imgui.text_disabled(f"... and {len(plan.conflicts) - 8} more")
    imgui.text(f"The run's tangents go back on {plan.restored} other key(s) either way (one undo step).")
    answer: bool | None = None
    chosen = imgui.button("Revert them too (discard those edits)")
    if chosen:
        answer = True
    imgui.same_line()
    if imgui.button("Keep my edits on them"):
        answer = False
        chosen = True
    imgui.same_line()
    cancel = imgui.button("Cancel") or imgui.is_key_pressed(imgui.Key.escape, False)
    if chosen or cancel:
        state.resolve_revert(answer if chosen else None)
        imgui.close_current_popup()
    imgui.end_popup()


def progress_label(st: SessionStatus, budget: int) -> tuple[float, str]:
    """The progress bar's fraction and text: evaluations of the budget, and while one evaluation of a
    long clip runs (a gradient, a Gauss-Newton model: seconds), its share of samples done, counted in
    the bar as that share of one evaluation."""
    if st.state is not SessionState.RUNNING:
        return 1.0, f"{st.evaluations} / {budget} evaluations"
    label = f"{st.evaluations} / {budget} evaluations"
    part = 0.0
    if 0 < st.steps_total:  # short: the panel is narrow (the counts are the bar's tooltip)
        part = min(st.steps_done / st.steps_total, 1.0)
        label += f", next {100 * part:.0f} %"
    return min((st.evaluations + part) / budget, 1.0), label


def samples_line(st: SessionStatus) -> str:
    """The progress bar's tooltip while an evaluation's samples are counted ("" when none are)."""
    if st.state is not SessionState.RUNNING or st.steps_total <= 0:
        return ""
    return (
        f"the evaluation in hand: {st.steps_done:,} of {st.steps_total:,} steps done (a gradient: two a "
        "sample, its physics, then its curves' derivatives; a Gauss-Newton model: one a node)"
    )


def _gui_progress(state: EditorState, run: OptimizerRun, st: SessionStatus) -> None:
    """Evaluations against the budget, elapsed time, and once the run ends its reason and checked cost."""
    budget = max(state.options.max_evaluations, 1)
    if not run.ready and st.state is SessionState.RUNNING:
        imgui.progress_bar(0.0, imgui.ImVec2(-1, 0), "setting up the physics model...")
    else:
        done, label = progress_label(st, budget)
        imgui.progress_bar(done, imgui.ImVec2(-1, 0), label)
        line = samples_line(st)
        if line:
            imgui.set_item_tooltip(line)
    reason = f" ({st.stopped_reason})" if st.stopped_reason else ""
    imgui.text_wrapped(f"{st.state}{reason}   {st.elapsed:.2f} s   generation {st.generation}")
    if state.runs.running():
        restart = imgui.small_button("Restart from the best")
        imgui.set_item_tooltip("the optimizer starts over from the best so far (a new generation)")
        if restart:
            state.restart_optimization()
    if st.state is SessionState.RUNNING and st.weights != state.weights:
        wrapped_disabled("(the run keeps its weights: the document's changes apply to the next run)")
    if st.checking:
        wrapped_disabled(f"checking the result at {CHECK_REFINE}x the nodes...")
    if st.checked_cost is not None and st.state is SessionState.FINISHED:
        error = st.check_relative_error
        rel = f" (relative error {error:.2g})" if error is not None else ""
        imgui.text_wrapped(f"checked cost {st.checked_cost:.5g}{rel}")
        if error is not None and error > CHECK_WARNING:  # the reported cost is not converged
            wrapped_colored(
                imgui.ImVec4(1.0, 0.7, 0.3, 1.0),
                f"the check at {CHECK_REFINE}x the nodes differs by {100 * error:.1f} %",
            )
    if st.error:
        wrapped_colored(imgui.ImVec4(1.0, 0.4, 0.4, 1.0), st.error.splitlines()[0])


def _range_bounds(state: EditorState, term: TermSpec) -> str:
    """A range limit's bounds in the curve editor's display unit (degrees for rotations when it shows
    degrees; stored in radians)."""
    scene = state.document.scene
    ref = next((r for r in scene.channel_refs() if r.label(scene.rig) == term.channel), None)
    scale = unit_scale(ref, state.view.curves.degrees) if ref is not None else 1.0
    unit = " deg" if scale != 1.0 else (" rad" if ref is not None and ref.kind == "joint" else "")
    digits = 1 if scale != 1.0 else 2
    return f"[{term.lo * scale:.{digits}f}, {term.hi * scale:.{digits}f}]{unit}"


def _gui_terms(state: EditorState) -> None:
    """The scene's own cost terms: weights, removal, a range limit's bounds; a range limit or smoothness
    added in one click (the buttons first: they stay where they are as terms are added)."""
    imgui.separator_text("cost terms")
    terms = list(state.document.scene.settings.terms)
    _add_term_buttons(state, terms)
    for k, term in enumerate(terms):
        if imgui.small_button(f"x##t{k}"):  # first: the row's label wraps in what the panel leaves
            del terms[k]
            state.set_terms(tuple(terms), "remove cost term")
            return
        imgui.same_line()
        imgui.set_next_item_width(80)
        changed, weight = imgui.drag_float(f"##w{k}", term.weight, 0.05, 0.0, 1000.0, "%.2f")
        released = imgui.is_item_deactivated_after_edit()
        imgui.same_line()
        label = term.label if term.kind != "range" else f"{term.label} {_range_bounds(state, term)}"
        imgui.text_wrapped(label)
        if changed:
            terms[k] = replace(term, weight=float(max(weight, 0.0)))
        if term.kind == "range":
            bounds = _range_fields(state, k, terms[k])
            changed, released = changed or bounds[0], released or bounds[1]
            terms[k] = bounds[2]
        if changed:  # a drag previews; its release is one undo step
            scene = state.document.scene
            state.preview_edit(
                replace(scene, settings=replace(scene.settings, terms=tuple(terms))), "tune cost term"
            )
        if released:
            state.document.end_gesture("tune cost term")


def _add_term_buttons(state: EditorState, terms: list[TermSpec]) -> None:
    """A range limit on the curve picked (the selected keys' or the legend's, else the first shown), at
    the extent it has now, unless it has one; smoothness, unless the scene has it."""
    scene = state.document.scene
    shown = [r for r in state.shown_channels() if r.kind == "joint"]
    cv = state.view.curves
    picked = [r for r in shown if r in cv.keys.channels() or r in cv.active]
    ref = next(iter(picked or shown), None)
    if ref is not None:
        label = ref.label(scene.rig)
        has = any(t.kind == "range" and t.channel == label for t in terms)
        imgui.begin_disabled(has)
        add = imgui.small_button("+ range limit (current extent)")
        imgui.end_disabled()
        if add:
            values = scene.channel(ref).evaluate(np.linspace(scene.min_frame, scene.max_frame, 200))[0]
            terms.append(
                TermSpec("range", 10.0, channel=label, lo=float(values.min()), hi=float(values.max()))
            )
            state.set_terms(tuple(terms), "add range limit")
        # on a line of its own: a long channel name wraps in the panel's whole width
        wrapped_disabled(
            f"({label} has one)" if has else f"(on {label}{'' if picked else ', the first curve shown'})"
        )
    has_jerk = any(t.kind == "jerk" for t in terms)
    imgui.begin_disabled(has_jerk)
    if imgui.small_button("+ smoothness (jerk)"):
        terms.append(TermSpec("jerk", 1.0))
        state.set_terms(tuple(terms), "add smoothness term")
    imgui.end_disabled()


def _range_fields(state: EditorState, k: int, term: TermSpec) -> tuple[bool, bool, TermSpec]:
    """A range limit's bounds as two fields in the curve editor's unit: whether they changed, whether
    one was let go, and the term with them."""
    scene = state.document.scene
    ref = next((r for r in scene.channel_refs() if r.label(scene.rig) == term.channel), None)
    scale = unit_scale(ref, state.view.curves.degrees) if ref is not None else 1.0
    step, fmt = (0.2, "%.1f") if scale != 1.0 else (0.005, "%.3f")
    field = max((imgui.get_content_region_avail().x - imgui.get_style().item_spacing.x) / 2, 1.0)
    imgui.set_next_item_width(field)
    lo_changed, lo = imgui.drag_float(f"##lo{k}", term.lo * scale, step, 0.0, 0.0, "low " + fmt)
    lo_released = imgui.is_item_deactivated_after_edit()
    imgui.set_item_tooltip("the limit's lower bound (drag, or Ctrl+click to type)")
    imgui.same_line()
    imgui.set_next_item_width(-1)
    hi_changed, hi = imgui.drag_float(f"##hi{k}", term.hi * scale, step, 0.0, 0.0, "high " + fmt)
    hi_released = imgui.is_item_deactivated_after_edit()
    imgui.set_item_tooltip("the limit's upper bound (drag, or Ctrl+click to type)")
    lo_new, hi_new = (lo / scale, term.hi) if lo_changed else (term.lo, hi / scale if hi_changed else term.hi)
    lo_new, hi_new = min(lo_new, hi_new), max(lo_new, hi_new)  # never a range with its ends crossed
    return lo_changed or hi_changed, lo_released or hi_released, replace(term, lo=lo_new, hi=hi_new)
