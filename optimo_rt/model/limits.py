"""The bounds a scene and its options keep: past them the physics overflows (offsets, key values), the
work and memory grow past what a run can use (sizes: joints, frames, keys, samples x joints, pixels),
or a weight drowns every other term in rounding.

Each is generous for any real shot; input beyond one is refused with a one-line error naming it.
"""

from __future__ import annotations

from optimo_rt.errors import InputError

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

# -- sizes: what a scene may hold, checked when it is read, before any work (:func:`check_size`) -------
# Measured (docs/formats.md, 2-core machine): the cost of a motion grows with its samples (the cost
# integral's quadrature nodes: some 30 a frame where every frame is a key, as in mocap) x joints:
# `info --cost` on a random 219-joint x 2,000-frame BVH (13.1M) took 243 s and 11.6 GB; CMU 131_03
# unreduced is 1.26M (38 joints with their end sites, 1,101 frames, 79,344 keys), reduced 0.5 deg
# about 0.5M.
MAX_JOINTS = 4096  # joints of a rig (end sites with a length included)
MAX_FRAMES = 200_000  # a scene's frame range, max - min (28 min at 120 fps)
MAX_KEYS = 1_500_000  # keys on all channels
MAX_JOINT_SAMPLES = 4_000_000  # samples (quadrature nodes, or display samples if more) x joints
MAX_PIXELS = 1 << 28  # one render (every frame, both sides of --compare): 4 bytes each, twice when encoded


def check_size(
    source: str, place: str, frames: float, joints: int, keys: int, samples: int | None = None
) -> None:
    """Raise :class:`InputError` (one line naming ``source`` and ``place``) where a size passes its
    bound: ``joints``, ``frames`` (the frame range), ``samples`` x ``joints`` (unless None: not
    known yet), ``keys``."""

    def refuse(what: str, bound: str, remedy: str) -> None:
        raise InputError(source, place, f"{what}; the bound is {bound}: {remedy}")

    shorter = "cut the clip into shorter ones"
    if joints > MAX_JOINTS:
        refuse(f"{joints:,} joints", f"{MAX_JOINTS:,} joints", "remove joints the motion does not need")
    if frames > MAX_FRAMES:
        refuse(f"{frames:,.0f} frames", f"{MAX_FRAMES:,} frames", shorter)
    product = (samples or 0) * max(joints, 1)
    if product > MAX_JOINT_SAMPLES:
        refuse(
            f"{samples:,} samples x {joints:,} joints = {product / 1e6:.3g}M joint samples",
            f"{MAX_JOINT_SAMPLES:,} joint samples",
            shorter,
        )
    if keys > MAX_KEYS:
        refuse(f"{keys:,} keys", f"{MAX_KEYS:,} keys", shorter)
