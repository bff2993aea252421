"""What an export format cannot hold of a scene, said before it is lost (one warning per item).

optimo-rt's own format holds everything. The others hold:
- ``optimo`` (the original OptiMo JSON): the rig, keys and aligned tangents, IK handles, frame range
  and rate (broken tangents are written aligned, to their out side).
- ``anim`` (Maya .anim): the curves (keys and tangents) of rotations, translations and IK targets,
  by node name, lengths in centimetres.
- ``gltf``: the character and the motion sampled as rotations (and every joint's translation).
- ``bvh``: the skeleton and the motion sampled as Euler angles (and positions: the root's and every
  joint's with translation channels).
"""

from __future__ import annotations

from optimo_rt.model.scene import Scene, Settings, Weights

_DEFAULT = Settings()

_HOLDS = {
    "native": {"settings", "weights", "terms", "character", "keys", "broken", "ik", "translation", "units"},
    "optimo": {"keys", "ik"},
    "anim": {"keys", "broken", "ik", "translation", "units"},  # lengths written in cm
    "gltf": {"character", "translation", "units"},
    "bvh": {"translation"},
}


def export_losses(scene: Scene, fmt: str) -> list[str]:
    """One line per thing of ``scene`` that format ``fmt`` drops."""
    holds = _HOLDS[fmt]
    s = scene.settings
    out: list[str] = []
    if "units" not in holds and s.meters_per_unit != 1.0:
        out.append(f"the length unit ({s.meters_per_unit:g} m per unit): lengths are written in scene units")
    if "weights" not in holds and s.weights != Weights():
        w = s.weights
        parts = []
        if w.regularization != Weights().regularization:
            parts.append(f"regularization {w.regularization:g}")
        if w.joint_regularization:
            parts.append(f"{len(w.joint_regularization)} per-joint weight(s)")
        if w.kernels:
            parts.append(f"{len(w.kernels)} kernel(s)")
        out.append("the optimizer's weights (" + ", ".join(parts) + ")")
    if "terms" not in holds and (s.terms or s.torque_weight != 1.0):
        labels = [t.label for t in s.terms]
        if s.torque_weight != 1.0:
            labels.append(f"torque weight {s.torque_weight:g}")
        out.append(f"the cost terms ({', '.join(labels)})")
    if "settings" not in holds:
        changed = [
            name
            for name in ("gravity", "seconds_per_frame", "samples_per_frame", "selected", "max_evaluations",
                         "joint_limits", "keep_keyed_extent", "root", "contacts")
            if getattr(s, name) != getattr(_DEFAULT, name)
        ]
        if changed:
            out.append(f"the settings {', '.join(changed)}")
    if "character" not in holds and scene.character is not None:
        out.append(f"the character ({scene.character.path})")
    if "keys" not in holds:
        out.append(f"the keys and tangents ({scene.key_count()} keys): the motion is sampled")
    broken = sum(int(scene.channel(r).broken.sum()) for r in scene.channel_refs())
    if "keys" in holds and "broken" not in holds and broken:
        out.append(f"broken tangents ({broken} keys): each is written with its out tangent on both sides")
    if "ik" not in holds and scene.rig.ik_handles:
        names = ", ".join(h.name for h in scene.rig.ik_handles)
        out.append(f"the IK handles ({names}): their joints' solved rotations are written instead")
    moving = [j.name for j in scene.rig.joints if j.translation is not None]
    if "translation" not in holds and moving:
        out.append(f"the translation channels of {', '.join(moving[:4])}: each stays at its offset")
    return [f"{fmt} cannot hold {item}" for item in out]
