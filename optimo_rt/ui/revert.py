"""Revert an optimization without losing the hand edits made after it.

The run changed tangents only (the angle and the two handle lengths of some keys). Reverting puts
back, key by key, the tangents the run changed, wherever the animator has not touched that key's
handles since; keys and handles edited after the run keep their edits, and so does everything else
(moved, inserted or deleted keys, weights, cost terms). A key whose handles the run changed and the
animator edited again is a conflict: the editor asks whether to discard those edits (revert them
too) or keep them. Pure: scenes in, scenes out; no imgui.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from optimo_rt.errors import InputError
from optimo_rt.model.curves import TANGENT_COLUMNS, T
from optimo_rt.model.scene import ChannelRef, Scene

COLUMNS = list(TANGENT_COLUMNS)


@dataclass(frozen=True)
class RevertPlan:
    """The two ways to revert: keeping the later edits of conflicting keys, or discarding them."""

    keep_edits: Scene
    discard_edits: Scene
    conflicts: tuple[tuple[ChannelRef, int], ...]  # (channel, key index in the document) of each conflict
    restored: int  # keys whose tangents go back with no conflict


def _pairs(made_t: np.ndarray, now_t: np.ndarray) -> list[tuple[int, int]]:
    """(key in the document now, same key in the run's result): by index when no key was inserted or
    deleted since (a moved key stays itself), else by time."""
    if len(made_t) == len(now_t):
        return [(k, k) for k in range(len(now_t))]
    where = {float(t): k for k, t in enumerate(made_t)}
    return [(k, where[float(t)]) for k, t in enumerate(now_t) if float(t) in where]


def plan_revert(before: Scene, made: Scene, now: Scene) -> RevertPlan:
    """How to take ``now`` back to the tangents of ``before`` where the run (``before`` -> ``made``)
    changed them, keeping what the animator changed after the run."""
    keep, discard = now, now
    conflicts: list[tuple[ChannelRef, int]] = []
    restored = 0
    for ref in now.curve_refs():  # a free root's run shapes translations too
        kb, km, kn = before.channel(ref).keys, made.channel(ref).keys, now.channel(ref).keys
        if kb.shape != km.shape or np.array_equal(kb, km):
            continue  # the run left this channel alone
        keep_keys, discard_keys = kn.copy(), kn.copy()
        for k_now, k_made in _pairs(km[:, T], kn[:, T]):
            b, m, n = kb[k_made, COLUMNS], km[k_made, COLUMNS], kn[k_now, COLUMNS]
            if np.array_equal(b, m) or np.array_equal(n, b):
                continue  # the run did not change this key, or it is back as it was already
            discard_keys[k_now, COLUMNS] = b
            if np.array_equal(n, m):
                keep_keys[k_now, COLUMNS] = b
                restored += 1
            else:
                conflicts.append((ref, k_now))
        try:
            kept, discarded = now.channel(ref).with_keys(keep_keys), now.channel(ref).with_keys(discard_keys)
        except InputError:
            continue  # a key moved so far that the old handles no longer fit: the edit stays
        keep, discard = keep.with_channel(ref, kept), discard.with_channel(ref, discarded)
    original = before.original
    return RevertPlan(
        replace(keep, original=original), replace(discard, original=original), tuple(conflicts), restored
    )
