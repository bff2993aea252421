"""The bounds a scene and its options keep: past them the physics overflows (offsets, key values), the
samples do not fit in memory (frame ranges), or a weight drowns every other term in rounding.

Each is generous for any real shot; input beyond one is refused with a one-line error naming it.
"""

from __future__ import annotations

import os

MAX_FRAME = 1e7  # |frame| of a key, a range end, a kernel centre; handle lengths, in frames
# The shortest handle (frames) a key may have: below it a curve's bend is narrower than any quadrature
# resolves in bounded work (a 5e-324-frame handle made the pieces graded towards it endless).
MIN_HANDLE = 1e-6
MAX_ANGLE = 1e4  # radians: |rotation| of keys and held values (1,600 turns)
MAX_METERS = 1e4  # metres: |offset| and |IK target| components, after the scene's unit
MIN_FPS, MAX_FPS = 1e-3, 1e5  # frames per second (and 1 / seconds_per_frame)
MIN_METERS_PER_UNIT, MAX_METERS_PER_UNIT = 1e-6, 1e6
MAX_GRAVITY = 1e4  # m/s^2, each component
MAX_WEIGHT = 1e9  # regularization, per-joint, torque and term weights
MIN_SIGMA, MAX_SIGMA = 1e-3, 1e7  # a kernel's sigma, frames
MAX_SAMPLES_PER_FRAME = 1000
MAX_EVALUATIONS = 100_000_000
# Memory one sample of one joint takes while the cost is evaluated: angles, velocities, accelerations,
# world rotations and positions, the dynamics' state and the gradient's work arrays (an over-estimate).
BYTES_PER_JOINT_SAMPLE = 2048


def machine_memory() -> int:
    """Bytes of physical memory on this machine (a large default where the OS does not say)."""
    try:
        return int(os.sysconf("SC_PHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return 1 << 40
