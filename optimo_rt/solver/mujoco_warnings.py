"""MuJoCo's warnings become the tool's own: Python warnings of class :class:`MujocoWarning`.

Left alone, MuJoCo prints a warning and appends it to ``MUJOCO_LOG.TXT`` in the user's working
directory. With the handler installed (once, when the dynamics module is imported) a warning reaches
:mod:`warnings`, which the command line shows as ``optimo-rt: warning: ...`` and tests can catch.
"""

from __future__ import annotations

import warnings

import mujoco


class MujocoWarning(UserWarning):
    """A warning MuJoCo raised while building or evaluating a model."""


def _forward(message: str) -> None:
    warnings.warn(f"MuJoCo: {message}", MujocoWarning, stacklevel=1)


def install() -> None:
    """Route MuJoCo's warnings to :func:`warnings.warn` (process-wide, idempotent)."""
    mujoco.set_mju_user_warning(_forward)
