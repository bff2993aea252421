"""The cost plot across generations: a kernel added mid-run starts a new objective, marked on the plot
where its first probe was evaluated ("gen N"), and the panel says costs of different generations are
different objectives."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from optimo_rt.model.builtin import fox_tail
from optimo_rt.solver.session import SolverOptions
from optimo_rt.ui import optimizer_panel
from optimo_rt.ui.optimizer_panel import GENERATIONS_NOTE, gui_optimizer_panel
from optimo_rt.ui.state import EditorState
from tests.ui.headless import HeadlessImGui, optimized, settle_run, wait_until


def test_each_generation_is_marked_where_it_begins_on_the_cost_plot(
    gui: HeadlessImGui, monkeypatch: pytest.MonkeyPatch
) -> None:
    st = EditorState(fox_tail(), worker="thread")
    st.options = SolverOptions(max_evaluations=1_000_000)
    st.optimize()
    run = st.run
    assert run is not None
    wait_until(lambda: run.ready and run.status().evaluations > 30)
    st.add_kernel(st.document.scene.min_frame + 5.0)  # a new objective: generation 1
    wait_until(lambda: run.status().generation >= 1 and run.status().evaluations > 80)
    st.stop_optimization()
    settle_run(st)
    # where generation 1 begins, read probe by probe from the run's history (not from the plot's helper)
    history = run.history
    assert history is not None
    probes = history.indices(best_only=False)
    generations = [history.get(int(i)).generation for i in probes]
    first = next(int(i) for i, g in zip(probes, generations, strict=True) if g == 1)
    assert generations[0] == 0 and first > 0
    lines: list[tuple[str, list[float]]] = []
    texts: list[tuple[str, float]] = []
    drawn: list[str] = []
    with monkeypatch.context() as m:
        implot = optimizer_panel.implot
        real_lines, real_text = implot.plot_inf_lines, implot.plot_text

        def inf_lines(label: str, values: np.ndarray, *args: Any) -> None:
            lines.append((label, [float(v) for v in values]))
            real_lines(label, values, *args)

        def text(label: str, x: float, y: float, *args: Any) -> None:
            texts.append((label, x))
            real_text(label, x, y, *args)

        m.setattr(implot, "plot_inf_lines", inf_lines)
        m.setattr(implot, "plot_text", text)
        real_disabled = optimizer_panel.imgui.text_disabled

        def disabled(t: str) -> None:
            drawn.append(t)
            real_disabled(t)

        m.setattr(optimizer_panel.imgui, "text_disabled", disabled)
        gui.frame(lambda: gui_optimizer_panel(st))
    marks = [v for label, values in lines if label == "generation" for v in values]
    assert marks == [float(first)]  # one line, at generation 1's first probe
    assert ("gen 1", float(first)) in texts
    assert GENERATIONS_NOTE in drawn and "another objective" in GENERATIONS_NOTE
    st.close_run()


def test_a_run_of_one_generation_has_no_generation_marks(
    gui: HeadlessImGui, monkeypatch: pytest.MonkeyPatch
) -> None:
    st = optimized(fox_tail(), 80)
    labels: list[str] = []
    with monkeypatch.context() as m:
        real = optimizer_panel.implot.plot_inf_lines
        m.setattr(
            optimizer_panel.implot,
            "plot_inf_lines",
            lambda label, *a: (labels.append(label), real(label, *a)),
        )
        gui.frame(lambda: gui_optimizer_panel(st))
    assert "shown" in labels and "generation" not in labels
    st.close_run()
