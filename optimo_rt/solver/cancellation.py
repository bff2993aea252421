"""Giving up an evaluation in flight when its run is stopped or re-steered.

A cost gradient of a large rig (the Fox with every joint: 11,000 tangents, 2,460 quadrature nodes)
takes seconds; a Stop that waited for it would keep the animator waiting as long. The session hands
its evaluator a :class:`StopAwareDynamics`, which computes the inverse-dynamics gradients in slices of
samples (whole chunks of the model's characters, so every number is the one the unsliced call gives)
and asks the session's ``cancelled`` callable between slices; when it says yes the evaluation raises
:class:`EvaluationCancelled`, which the session's objective turns into the run's stop (or warm
restart), keeping the best iterate so far.

The hook is this one callable, ``cancelled() -> bool``: an evaluator that loops over chunks itself can
ask it between chunks just as well (and then need not be wrapped). Levenberg-Marquardt's Gauss-Newton
model does: ``Evaluator.gauss_newton(x, checkpoint)`` calls the session's checkpoint (which raises
once the run is stopped or re-steered) before each chunk of MuJoCo's characters
(``InverseDynamics.jacobians``) and each block of nodes of its normal equations.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from optimo_rt.model.curves import FloatArray
from optimo_rt.solver.dynamics import Dynamics, TorqueGradients
from optimo_rt.solver.rnea import SeedFunction

SLICE_SAMPLES = 512  # about how many samples go between two questions (rounded to whole chunks)


class EvaluationCancelled(Exception):
    """An evaluation given up because its run was stopped or re-steered while it ran."""


class StopAwareDynamics:
    """``inner`` (any :data:`~optimo_rt.solver.dynamics.Dynamics`) whose ``gradients`` ask
    ``cancelled()`` between slices of samples; everything else is ``inner``'s own."""

    def __init__(
        self,
        inner: Dynamics,
        cancelled: Callable[[], bool],
        slice_samples: int | None = None,
        progress: Callable[[int, int], None] | None = None,
    ):
        """``progress(done, total)``: told the samples done of the gradient in flight, before its first
        slice and after each (the evaluator sets it for each gradient it reports on)."""
        self.inner = inner
        self.cancelled = cancelled
        self.progress = progress
        chunk = int(getattr(inner, "copies", 1))  # MuJoCo's batched model: whole chunks per slice
        wanted = SLICE_SAMPLES if slice_samples is None else slice_samples
        self.slice_samples = chunk * max(1, round(wanted / chunk))
        self._positions: FloatArray | None = None

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    def compatible(self, scene: Any) -> bool:
        return bool(self.inner.compatible(scene))

    def run(self, q: FloatArray, qd: FloatArray, qdd: FloatArray) -> FloatArray:
        """``inner.run`` slice by slice of samples (each sample's torques and positions are its own),
        raising :class:`EvaluationCancelled` between slices once ``cancelled()`` holds."""
        n, step = len(q), self.slice_samples
        if n <= step:
            self._positions = None
            self._between_slices()
            return self.inner.run(q, qd, qdd)
        torques: list[FloatArray] = []
        positions: list[FloatArray] = []
        for start in range(0, n, step):
            self._between_slices()
            rows = slice(start, start + step)
            torques.append(self.inner.run(q[rows], qd[rows], qdd[rows]))
            positions.append(self.inner.positions())
        self._positions = np.concatenate(positions)
        return np.concatenate(torques)

    def _between_slices(self) -> None:
        if self.cancelled():
            raise EvaluationCancelled()

    def positions(self) -> FloatArray:
        return self._positions if self._positions is not None else self.inner.positions()

    def gradients(
        self, q: FloatArray, qd: FloatArray, qdd: FloatArray, seeds: SeedFunction, dofs: NDArray[np.intp]
    ) -> TorqueGradients:
        """``inner.gradients`` slice by slice of samples (each sample's numbers depend on its own row
        only; the seeds are asked with the rows of the whole), raising :class:`EvaluationCancelled`
        between slices once ``cancelled()`` holds."""
        n, step = len(q), self.slice_samples
        parts: list[TorqueGradients] = []
        for start in range(0, max(n, 1), step):
            self._between_slices()
            rows = slice(start, start + step)

            def shifted(
                block: slice, tau: FloatArray, pos: FloatArray, start: int = start
            ) -> tuple[FloatArray, FloatArray | None]:
                return seeds(slice(start + (block.start or 0), start + block.stop), tau, pos)

            if self.progress is not None:
                self.progress(start, n)
            parts.append(self.inner.gradients(q[rows], qd[rows], qdd[rows], shifted, dofs))
        if self.progress is not None:
            self.progress(n, n)
        if len(parts) == 1:
            out = parts[0]
        else:
            joined: dict[str, Any] = {}
            for f in fields(TorqueGradients):
                values = [getattr(p, f.name) for p in parts]
                joined[f.name] = None if values[0] is None else np.concatenate(values)
            out = TorqueGradients(**joined)
        self._positions = out.positions
        return out
