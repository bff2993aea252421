"""Reading channels and rigs out of JSON nodes, shared by the native and the OptiMo formats."""

from __future__ import annotations

import numpy as np

from optimo_rt.io.jsondoc import Node
from optimo_rt.model.curves import BROKEN, KEY_WIDTH, T_F, THETA_IN, Channel, full_keys, validate_keys
from optimo_rt.model.rig import IKHandle, Joint, Rig

# a key in JSON: (t, v, theta, t_b, t_f) aligned, or (t, v, theta_out, t_b, t_f, theta_in) broken
_ALIGNED_ROW = "5 numbers (t, v, theta, t_b, t_f)"
_BROKEN_ROW = "6 numbers (t, v, theta_out, t_b, t_f, theta_in) for broken tangents"


def read_keys(node: Node, broken: bool = False) -> np.ndarray:
    """Keys (K, 7) of a JSON list of rows; ``broken``: rows of 6 numbers (broken tangents) are allowed."""
    rows = []
    for item in node.items():
        values = item.items()
        if len(values) != 5 and not (broken and len(values) == 6):
            needs = f"{_ALIGNED_ROW} or {_BROKEN_ROW}" if broken else _ALIGNED_ROW
            raise item.fail(f"a key needs {needs}, got {len(values)}")
        numbers = [v.number() for v in values]
        rows.append([*numbers, numbers[2], 0.0] if len(numbers) == 5 else [*numbers, 1.0])
    keys = np.array(rows, dtype=np.float64).reshape(-1, KEY_WIDTH)
    validate_keys(keys, node.source, node.path)
    return full_keys(keys)


def key_rows(c: Channel, broken: bool = True) -> list[list[float]]:
    """A channel's keys as JSON rows (see :func:`read_keys`); without ``broken`` every key is written
    aligned (a broken key with its out angle on both sides)."""
    return [
        [float(x) for x in row[: T_F + 1]] + ([float(row[THETA_IN])] if broken and row[BROKEN] else [])
        for row in c.keys
    ]


def check_rig(rig: Rig, where: Node) -> None:
    """Unique joint names; IK handles that name existing joints on one chain."""
    seen: set[str] = set()
    for j in rig.joints:
        if j.name in seen:
            raise where.fail(f"joint name {j.name!r} appears twice")
        seen.add(j.name)
    for h in rig.ik_handles:
        for role, name in (("root", h.root), ("end effector", h.end_effector)):
            if name not in seen:
                raise where.fail(f"IK handle {h.name!r}: {role} joint {name!r} is not in the rig")
        try:
            rig.chain(h)
        except ValueError as e:
            raise where.fail(str(e)) from None
    chains = [set(rig.chain(h)) for h in rig.ik_handles]
    for a in range(len(chains)):
        for b in range(a + 1, len(chains)):
            if chains[a] & chains[b]:
                raise where.fail(
                    f"IK handles {rig.ik_handles[a].name!r} and {rig.ik_handles[b].name!r} share joints"
                )


def joint(name: str, parent: int, offset: tuple[float, ...], channels: list[Channel]) -> Joint:
    return Joint(name, parent, (offset[0], offset[1], offset[2]), (channels[0], channels[1], channels[2]))


def ik_handle(name: str, root: str, effector: str, channels: list[Channel]) -> IKHandle:
    return IKHandle(name, root, effector, (channels[0], channels[1], channels[2]))
