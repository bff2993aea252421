"""What the optimizer may change, chosen apart from what is shown: the joints (and IK handles) of the
document's ``Settings.selected``, saved with it and undoable; empty means every animated one. The
hierarchy's selection only chooses the curves shown (as a solver's target set in Maya is its own list,
not the outliner's selection). UI thread only; no imgui here.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from optimo_rt.model.scene import Scene
from optimo_rt.ui.scene_edits import edit_settings

if TYPE_CHECKING:
    from optimo_rt.ui.state import EditorState


def animated_owners(scene: Scene) -> list[str]:
    """Every joint and IK handle with an animated channel, by name, sorted."""
    return sorted({r.owner_name(scene.rig) for r in scene.channel_refs() if scene.channel(r).animated})


def optimized_owners(scene: Scene) -> set[str]:
    """The animated joints and IK handles the optimizer may change (``Settings.selected``; empty: all)."""
    animated = set(animated_owners(scene))
    chosen = set(scene.settings.selected)
    return animated if not chosen else chosen & animated


def set_optimized(state: EditorState, name: str, on: bool) -> None:
    """Add ``name`` to the joints optimized, or take it out (one undo step). Every animated joint in the
    set is stored as the empty set ("all": a joint animated later is optimized too); the last one
    cannot be taken out (the set would be empty, which means all)."""
    scene = state.document.scene
    animated = set(animated_owners(scene))
    before = optimized_owners(scene)
    chosen = before | {name} if on else before - {name}
    if chosen == before:
        return
    if not chosen:
        state.message = f"{name} is the only joint optimized: mark another before taking it out"
        return
    selected = () if chosen == animated else tuple(sorted(chosen))
    verb = "optimize" if on else "do not optimize"
    edit_settings(state, f"{verb} {name}", selected=selected)


def optimize_all(state: EditorState) -> None:
    """Every animated joint optimized (one undo step; none when they all are)."""
    if state.document.scene.settings.selected:
        edit_settings(state, "optimize every joint", selected=())


def optimize_only(state: EditorState, names: set[str]) -> None:
    """Exactly ``names`` (of the animated ones) optimized: the curves shown, say (one undo step)."""
    scene = state.document.scene
    chosen = names & set(animated_owners(scene))
    if not chosen or chosen == optimized_owners(scene):
        return
    selected = () if chosen == set(animated_owners(scene)) else tuple(sorted(chosen))
    edit_settings(state, "optimize the joints shown", selected=selected)
