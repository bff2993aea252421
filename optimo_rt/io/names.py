"""Joint and IK handle names as an export format can hold them.

Maya .anim and BVH separate words by white space, so a name such as ``tail 02`` would split in two
(the .anim reader rejects the file; BVH gets ``JOINT tail 02``). Exports write such names escaped:
every character the format cannot hold becomes ``_`` (a .anim name also may not begin with a digit),
and a name that then collides with another gets ``_2``, ``_3``, ... The mapping is a function of the
rig alone, so importing a .anim back onto the same rig finds its joints again.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

# Maya node names: letters, digits, underscores, and ':' between namespaces; not starting with a digit
_ANIM_BAD = re.compile(r"[^A-Za-z0-9_:]")
# BVH: a name is one word; braces would be read as the hierarchy's
_BVH_BAD = re.compile(r"[\s{}]")

FORMATS = {"anim": _ANIM_BAD, "bvh": _BVH_BAD}


def text_problem(value: str) -> str | None:
    """Why ``value`` is not text every file can hold (a JSON escape such as ``\\ud800`` decodes to a
    lone surrogate, which no UTF-8 file can hold), or None."""
    try:
        value.encode("utf-8")
    except UnicodeEncodeError as e:
        return f"holds a lone surrogate {value[e.start]!r} at character {e.start}: not text"
    return None


def _escape(name: str, fmt: str) -> str:
    out = FORMATS[fmt].sub("_", name) or "_"
    if fmt == "anim" and out[0].isdigit():
        out = "_" + out
    return out


def export_names(names: Sequence[str], fmt: str) -> dict[str, str]:
    """Each name -> how format ``fmt`` ("anim" or "bvh") writes it; names it can hold stay as they are."""
    taken = {n for n in names if _escape(n, fmt) == n}
    out: dict[str, str] = {}
    for name in names:
        if name in taken:
            out[name] = name
            continue
        base = _escape(name, fmt)
        candidate, n = base, 1
        while candidate in taken:
            n += 1
            candidate = f"{base}_{n}"
        taken.add(candidate)
        out[name] = candidate
    return out


def changed_names(names: Sequence[str], fmt: str) -> list[tuple[str, str]]:
    """The names format ``fmt`` writes differently, as (name, written) pairs."""
    return [(a, b) for a, b in export_names(names, fmt).items() if a != b]
