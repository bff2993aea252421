"""GL programs built from the shader files under ``shaders/`` (found through :mod:`optimo_rt.resources`)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from optimo_rt.resources import shader_source


def program(ctx: Any, name: str, varyings: Sequence[str] = ()) -> Any:
    """``shaders/NAME.vert`` (+ ``NAME.frag`` unless transform-feedback ``varyings`` are asked for)."""
    vertex = shader_source(f"{name}.vert")
    if varyings:
        return ctx.program(vertex_shader=vertex, varyings=list(varyings))
    return ctx.program(vertex_shader=vertex, fragment_shader=shader_source(f"{name}.frag"))
