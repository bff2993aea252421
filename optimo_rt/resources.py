"""Where the shaders and assets live: beside the package in a source tree, inside it in a wheel."""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


def resource_dir(kind: str) -> Path:
    """The ``shaders`` or ``assets`` folder (a built wheel carries them under ``optimo_rt/_data``)."""
    if kind not in ("shaders", "assets"):
        raise ValueError(f"unknown resource kind {kind!r}")
    for candidate in (_PACKAGE / "_data" / kind, _PACKAGE.parent / kind):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(
        f"optimo-rt's {kind} folder is missing (looked in {_PACKAGE / '_data'} and {_PACKAGE.parent})"
    )


def shader_source(name: str) -> str:
    path = resource_dir("shaders") / name
    if not path.is_file():
        raise FileNotFoundError(f"shader {name!r} not found in {path.parent}")
    return path.read_text(encoding="utf-8")
