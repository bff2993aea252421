"""The run's lifecycle as a table: every phase x every event, the refused ones included, against a
table written out here by hand (not read from the product's)."""

from __future__ import annotations

import pytest

from optimo_rt.ui.run_lifecycle import RunEvent, RunLifecycle, RunPhase

# phase -> the events it takes and where each leads; every other event is refused (the phase stays)
EXPECTED: dict[str, dict[str, str]] = {
    "idle": {"start": "running", "close": "idle"},
    "running": {
        "steer": "running", "restart": "running", "stop": "stopping", "worker ended": "ended",
        "cancel": "settled", "take over": "settled", "adopt": "settled", "revert": "settled",
        "fail": "idle", "close": "idle",
    },
    "stopping": {
        "worker ended": "ended", "cancel": "settled", "take over": "settled", "adopt": "settled",
        "revert": "settled", "fail": "idle", "close": "idle",
    },
    "ended": {
        "land": "settled", "cancel": "settled", "take over": "settled", "adopt": "settled",
        "revert": "settled", "close": "idle",
    },
    "settled": {
        "start": "running", "worker ended": "settled", "take over": "settled", "adopt": "settled",
        "revert": "settled", "fail": "idle", "close": "idle",
    },
}  # fmt: skip

# how each phase is reached from a new lifecycle
PATH = {
    "idle": [],
    "running": ["start"],
    "stopping": ["start", "stop"],
    "ended": ["start", "worker ended"],
    "settled": ["start", "worker ended", "land"],
}


def _in(phase: str) -> RunLifecycle:
    life = RunLifecycle()
    for event in PATH[phase]:
        assert life.fire(RunEvent(event))
    assert life.phase == phase
    return life


def test_the_table_names_every_phase_and_event() -> None:
    assert {p.value for p in RunPhase} == set(EXPECTED)
    events = {e.value for e in RunEvent}
    assert all(set(taken) <= events for taken in EXPECTED.values())


@pytest.mark.parametrize("phase", sorted(EXPECTED))
@pytest.mark.parametrize("event", sorted(e.value for e in RunEvent))
def test_each_phase_takes_or_refuses_each_event(phase: str, event: str) -> None:
    life = _in(phase)
    after = EXPECTED[phase].get(event)
    assert life.allows(RunEvent(event)) is (after is not None)
    assert life.fire(RunEvent(event)) is (after is not None)
    assert life.phase == (after or phase)  # a refused event changes nothing


def test_only_a_run_whose_result_is_to_land_is_undecided() -> None:
    assert [p for p in EXPECTED if _in(p).undecided] == ["running", "stopping", "ended"]
