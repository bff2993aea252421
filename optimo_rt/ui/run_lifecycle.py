"""The optimizer run's lifecycle against the document: named states, named events, one table.

A run is in exactly one :class:`RunPhase`; every change of phase is an :class:`RunEvent` looked up in
:data:`TRANSITIONS`. An event missing from the table is refused: nothing happens (the caller then does
nothing either). :class:`~optimo_rt.ui.run_view.RunView` is the one owner of a lifecycle; the windows
reach it only through :class:`~optimo_rt.ui.state.EditorState`.

- ``IDLE``: no run (or the last one failed; the panel says why).
- ``RUNNING``: the run optimizes; the view follows it and its best lands in the document when it ends;
  steering (weights, kernels) re-optimizes it from its best as a new generation.
- ``STOPPING``: the animator stopped it; its best lands when the worker reports the end; steering now
  only changes the document.
- ``ENDED``: the worker has ended; its result lands at the next frame that allows it (not while an
  iterate is previewed, nor during a drag).
- ``SETTLED``: what the run gives the document is decided (its result landed, or it improved nothing,
  or the animator adopted an iterate, reverted, cancelled it with Undo, or edited by hand): nothing
  lands on its own any more. Adopt and Revert still work on its iterates.

Pure logic: no imgui, no threads.
"""

from __future__ import annotations

from enum import StrEnum


class RunPhase(StrEnum):
    IDLE = "idle"
    RUNNING = "running"
    STOPPING = "stopping"
    ENDED = "ended"
    SETTLED = "settled"


class RunEvent(StrEnum):
    START = "start"  # Optimize: a new run of the document (the run before, if any, settled first)
    STEER = "steer"  # new steering settings while it runs: a new generation from its best
    RESTART = "restart"  # the running optimizer starts over from its best (a new generation)
    STOP = "stop"  # the animator's Stop (or Esc): keep the best, land it when the worker ends
    WORKER_ENDED = "worker ended"  # the worker reported its end and sent its last iterates
    LAND = "land"  # the ended run's result is taken (one undo step), or refused for no improvement
    CANCEL = "cancel"  # Undo while the run's result is still to land: the document stays as it is
    TAKE_OVER = "take over"  # a hand edit: what is on screen becomes the document first
    ADOPT = "adopt"  # an iterate (the previewed one, else the best) becomes the document
    REVERT = "revert"  # the run's tangents go back
    FAIL = "fail"  # the run could not set up or its worker failed
    CLOSE = "close"  # the document goes (open, recovery, quit)


P, E = RunPhase, RunEvent
_UNDECIDED = (P.RUNNING, P.STOPPING, P.ENDED)  # runs whose result has not been decided yet
_WITH_RUN = (*_UNDECIDED, P.SETTLED)

TRANSITIONS: dict[tuple[RunPhase, RunEvent], RunPhase] = {
    **{(p, E.START): P.RUNNING for p in (P.IDLE, P.SETTLED)},
    (P.RUNNING, E.STEER): P.RUNNING,
    (P.RUNNING, E.RESTART): P.RUNNING,
    (P.RUNNING, E.STOP): P.STOPPING,
    (P.RUNNING, E.WORKER_ENDED): P.ENDED,
    (P.STOPPING, E.WORKER_ENDED): P.ENDED,
    (P.SETTLED, E.WORKER_ENDED): P.SETTLED,  # a cancelled or adopted run's worker winding down
    (P.ENDED, E.LAND): P.SETTLED,
    **{(p, E.CANCEL): P.SETTLED for p in _UNDECIDED},
    **{(p, E.TAKE_OVER): P.SETTLED for p in _WITH_RUN},
    **{(p, E.ADOPT): P.SETTLED for p in _WITH_RUN},
    **{(p, E.REVERT): P.SETTLED for p in _WITH_RUN},
    **{(p, E.FAIL): P.IDLE for p in (P.RUNNING, P.STOPPING, P.SETTLED)},
    **{(p, E.CLOSE): P.IDLE for p in RunPhase},
}


class RunLifecycle:
    """The phase of the editor's run; changed only by :meth:`fire`."""

    def __init__(self) -> None:
        self._phase = RunPhase.IDLE

    @property
    def phase(self) -> RunPhase:
        return self._phase

    def allows(self, event: RunEvent) -> bool:
        return (self._phase, event) in TRANSITIONS

    def fire(self, event: RunEvent) -> bool:
        """Take ``event``: the new phase, and True; False (and no change) where the table refuses it."""
        after = TRANSITIONS.get((self._phase, event))
        if after is None:
            return False
        self._phase = after
        return True

    @property
    def undecided(self) -> bool:
        """A run whose result is still to land (running, stopping or ended)."""
        return self._phase in _UNDECIDED
