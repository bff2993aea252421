"""The one place GL contexts are made: a standalone EGL context (no display) or the editor window's.

Only the thread that made a context may use it. Contexts use moderngl's ``context_gc`` mode: GL
objects are released by ``ctx.gc()`` on the GL thread, never by Python's collector on another thread.
"""

from __future__ import annotations

import os
from typing import Any

from optimo_rt.errors import InputError

GL_VERSION = 330


def standalone_context() -> Any:
    """An offscreen OpenGL 3.3+ context through EGL (Mesa llvmpipe here, a GPU where there is one)."""
    import moderngl

    if "MESA_SHADER_CACHE_DIR" not in os.environ:
        cache = os.path.join(os.path.expanduser("~"), ".cache", "optimo-rt-mesa")
        try:
            os.makedirs(cache, exist_ok=True)
            os.environ["MESA_SHADER_CACHE_DIR"] = cache
        except OSError:
            os.environ["MESA_SHADER_CACHE_DISABLE"] = "true"
    try:
        create: Any = moderngl.create_standalone_context  # its stubs misdescribe the keyword arguments
        ctx = create(backend="egl", require=GL_VERSION)
    except Exception as e:
        raise InputError("EGL", "", f"no offscreen OpenGL {GL_VERSION / 100:.1f} context: {e}") from None
    ctx.gc_mode = "context_gc"
    return ctx


def window_context() -> Any:
    """A moderngl wrapper of the GL context current on this thread (the editor's window)."""
    import moderngl

    ctx = moderngl.create_context(require=GL_VERSION)
    ctx.gc_mode = "context_gc"
    return ctx


def renderer_name(ctx: Any) -> str:
    info = ctx.info
    return f"{info.get('GL_RENDERER', '?')} / {info.get('GL_VERSION', '?')}"


def collect_garbage(ctx: Any) -> int:
    """Release GL objects whose Python wrappers were dropped (``context_gc`` mode); call on the GL thread.

    Objects released by hand are queued too (as already-invalid handles) and are skipped here.
    """
    queue = ctx.objects
    alive = [o for o in queue if type(o).__name__ != "InvalidObject"]
    queue.clear()
    queue.extend(alive)
    return int(ctx.gc())
