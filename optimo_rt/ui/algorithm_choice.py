"""Which algorithm a run uses, and why, as the optimizer panel shows it: "Auto" (the default) takes the
fastest that the scene allows (``default_algorithm``: Levenberg-Marquardt wherever the cost is a sum of
squares), resolved when the run has built its problem; BOBYQA, the paper's, stays one click away. The
panel names the algorithm that ran and the reason. UI thread only (``resolve`` on the run's setup thread).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

from imgui_bundle import imgui

from optimo_rt.errors import InputError
from optimo_rt.solver.problem import Problem, nothing_free
from optimo_rt.solver.session import AUTO, SolverOptions, check_problem_size, default_algorithm
from optimo_rt.ui.text_fit import wrapped_disabled

if TYPE_CHECKING:
    from optimo_rt.ui.run_view import OptimizerRun
    from optimo_rt.ui.state import EditorState

BOBYQA = "bobyqa"


@dataclass(frozen=True)
class Choice:
    algorithm: str  # SolverOptions.algorithm
    name: str  # in the box and the panel's line
    purpose: str  # in the list


CHOICES = (
    Choice(AUTO, "Auto", "the fastest that takes the scene"),
    Choice(BOBYQA, "BOBYQA (the paper's)", "derivative-free"),
    Choice("lm", "Levenberg-Marquardt", "fastest; no IK, no plugin terms"),
    Choice("lbfgs", "L-BFGS", "gradient; many bones"),
    Choice("mma", "MMA", "gradient"),
    Choice("slsqp", "SLSQP", "gradient"),
)


def choice(algorithm: str) -> Choice:
    return next((c for c in CHOICES if c.algorithm == algorithm), Choice(algorithm, algorithm, ""))


def refusal(problem: Problem, algorithm: str) -> str:
    """Why ``algorithm`` cannot run ``problem`` ("" when it can, and for Auto, which takes any scene;
    a scene with nothing to optimize is no algorithm's to refuse: the run says why)."""
    if algorithm == AUTO or nothing_free(problem):
        return ""
    try:
        check_problem_size(problem, SolverOptions(algorithm=algorithm), "")
    except InputError as e:
        return e.message.rstrip(": ")
    return ""


def fallback_note(algorithm: str, why: str) -> str:
    """The note shown where a chosen algorithm gave way to Auto."""
    return f"{why}: the algorithm is Auto again (it was {choice(algorithm).name})"


def resolve(problem: Problem, options: SolverOptions) -> tuple[SolverOptions, str, bool]:
    """The options a run of ``problem`` uses (Auto resolved), the panel's line on the algorithm, and
    whether the chosen algorithm could not run it and Auto took its place (never a failing run)."""
    why = refusal(problem, options.algorithm)
    if options.algorithm == AUTO or why:
        algorithm, reason = default_algorithm(problem)
        note = f"Auto: {reason}"
        if why:
            note = f"{fallback_note(options.algorithm, why)}. {note}"
        return replace(options, algorithm=algorithm), note, bool(why)
    return options, f"{choice(options.algorithm).name}, as chosen", False


def gui_algorithm_combo(state: EditorState) -> None:
    """The algorithm box (the short name shown; the list says what each is for) and, unless BOBYQA is
    chosen, the one click to it."""
    current = state.options.algorithm
    bobyqa = current != BOBYQA
    width = imgui.calc_text_size("BOBYQA").x + 2 * imgui.get_style().frame_padding.x
    imgui.set_next_item_width(-(width + imgui.get_style().item_spacing.x) if bobyqa else -1)
    if imgui.begin_combo("##algorithm", choice(current).name):
        for c in CHOICES:
            if imgui.selectable(f"{c.name}: {c.purpose}", c.algorithm == current)[0]:
                state.options = replace(state.options, algorithm=c.algorithm)
        imgui.end_combo()
    if bobyqa:
        imgui.same_line()
        pressed = imgui.small_button("BOBYQA")
        imgui.set_item_tooltip("BOBYQA (the paper's, derivative-free): slower, any cost")
        if pressed:
            state.options = replace(state.options, algorithm=BOBYQA)


def gui_algorithm_ran(run: OptimizerRun) -> None:
    """The line naming the algorithm the run uses and why (once its problem is built)."""
    if run.algorithm_note:
        wrapped_disabled(run.algorithm_note)
