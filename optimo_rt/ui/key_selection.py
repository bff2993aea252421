"""The curve editor's key selection: which keys of which channels are selected.

Keys are named by channel and index; :meth:`KeySelection.prune` drops those that no longer exist
(after an undo, a deletion) or whose curves are no longer shown. Pure data, no imgui.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from typing import Literal

from optimo_rt.model.scene import ChannelRef, Scene

SelectionMode = Literal["replace", "add", "remove", "toggle"]  # what a pick does to the selection


@dataclass
class KeySelection:
    keys: dict[ChannelRef, frozenset[int]] = field(default_factory=dict)

    def __len__(self) -> int:
        return sum(len(v) for v in self.keys.values())

    def __bool__(self) -> bool:
        return any(self.keys.values())

    def __contains__(self, item: tuple[ChannelRef, int]) -> bool:
        ref, k = item
        return k in self.keys.get(ref, frozenset())

    def __iter__(self) -> Iterator[tuple[ChannelRef, int]]:
        for ref, ks in self.keys.items():
            for k in sorted(ks):
                yield ref, k

    def indices(self) -> dict[ChannelRef, list[int]]:
        return {ref: sorted(ks) for ref, ks in self.keys.items() if ks}

    def channels(self) -> list[ChannelRef]:
        return [ref for ref, ks in self.keys.items() if ks]

    def clear(self) -> None:
        self.keys.clear()

    def select(self, items: Iterable[tuple[ChannelRef, int]], mode: SelectionMode = "replace") -> None:
        """``mode``: "replace" the selection, "add" to it, "toggle" each item, or "remove" them."""
        items = list(items)
        if mode == "replace":
            self.keys.clear()
            mode = "add"
        for ref, k in items:
            have = set(self.keys.get(ref, frozenset()))
            if mode == "add":
                have.add(k)
            elif mode == "remove":
                have.discard(k)
            elif mode == "toggle":
                have ^= {k}
            else:
                raise ValueError(f"unknown selection mode {mode!r}")
            self.keys[ref] = frozenset(have)

    def prune(self, scene: Scene, shown: Iterable[ChannelRef]) -> None:
        """Drop keys that the scene no longer has and channels no longer shown."""
        keep = set(shown)
        self.keys = {
            ref: frozenset(k for k in ks if k < len(scene.channel(ref).keys))
            for ref, ks in self.keys.items()
            if ref in keep
        }
