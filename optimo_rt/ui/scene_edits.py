"""Edits of the scene's settings and rig from the editor's panels (the optimize set, joint limits, the
limits switches), each one undo step through the document's normal path.

A running run's shown iterate becomes the document first (as for any hand edit: ``RunView.take_over``),
then the change is made on that document: the edit never drops the run's result. UI thread only.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING, Any

from optimo_rt.model.rig import Joint, Rig
from optimo_rt.model.scene import Scene

if TYPE_CHECKING:
    from optimo_rt.ui.state import EditorState


def edit_scene(
    state: EditorState, change: Callable[[Scene], Scene], label: str, gesture: bool = False
) -> None:
    """Apply ``change`` to the document as one undo step named ``label`` (``gesture``: part of a drag,
    one step when the drag ends)."""
    state.runs.take_over()
    scene = change(state.document.scene)
    if gesture:
        state.doc.preview(scene, label)
    else:
        state.doc.push(scene, label)


def edit_settings(state: EditorState, label: str, **changes: Any) -> None:
    """Change fields of the document's ``Settings`` (one undo step)."""
    edit_scene(state, lambda s: replace(s, settings=replace(s.settings, **changes)), label)


def with_joint(scene: Scene, joint: Joint) -> Scene:
    """``scene`` with its rig's joint of the same name replaced by ``joint``."""
    rig = scene.rig
    joints = list(rig.joints)
    joints[rig.index(joint.name)] = joint
    return replace(scene, rig=Rig(tuple(joints), rig.ik_handles))
