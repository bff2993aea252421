"""Which algorithm a run uses, and why, as the optimizer panel shows it: "Auto" (the default) takes the
fastest that the scene allows (``default_algorithm``: Levenberg-Marquardt wherever the cost is a sum of
squares), resolved when the run has built its problem; BOBYQA, the paper's, stays one click away. The
panel names the algorithm that ran and the reason. UI thread only (``resolve`` on the run's setup thread).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

from imgui_bundle import imgui

from optimo_rt.solver.problem import Problem
from optimo_rt.solver.session import AUTO, SolverOptions, default_algorithm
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


def resolve(problem: Problem, options: SolverOptions) -> tuple[SolverOptions, str]:
    """The options a run of ``problem`` uses (Auto resolved) and the panel's line on the algorithm."""
    if options.algorithm == AUTO:
        algorithm, why = default_algorithm(problem)
        return replace(options, algorithm=algorithm), f"Auto: {why}"
    return options, f"{choice(options.algorithm).name}, as chosen"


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
