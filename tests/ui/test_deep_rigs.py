"""The editor's hierarchy draws a rig that is one long chain (a rope, a tail) without recursion."""

from __future__ import annotations

from imgui_bundle import imgui

from optimo_rt.model.curves import Channel
from optimo_rt.model.rig import Joint, Rig
from optimo_rt.model.scene import Scene
from optimo_rt.ui.state import EditorState

from .headless import HeadlessImGui


def test_a_2000_joint_chain_draws_every_row_in_tree_order(gui: HeadlessImGui) -> None:
    from optimo_rt.ui.hierarchy import gui_hierarchy

    count = 2000  # deeper than Python's default recursion limit of 1,000
    joints = tuple(
        Joint(f"link{k}", k - 1, (0.0, 0.01 if k else 1.0, 0.0), (Channel(), Channel(), Channel()))
        for k in range(count)
    )
    st = EditorState(Scene(Rig(joints), 1.0, 24.0, 24.0, name="rope"), worker="thread")
    drawn: list[str] = []
    opened, popped = [0], [0]
    original_node, original_pop = imgui.tree_node_ex, imgui.tree_pop

    def node(label: str, flags: int = 0) -> bool:
        drawn.append(label.split("##")[0])
        is_open = bool(original_node(label, flags))
        opened[0] += is_open
        return is_open

    def pop() -> None:
        popped[0] += 1
        original_pop()

    imgui.tree_node_ex, imgui.tree_pop = node, pop  # type: ignore[assignment]
    try:
        gui.frame(lambda: gui_hierarchy(st))
    finally:
        imgui.tree_node_ex, imgui.tree_pop = original_node, original_pop  # type: ignore[assignment]
    assert drawn == [f"link{k}" for k in range(count)]  # open by default: parent before child, all of them
    assert opened[0] == popped[0] == count  # every opened node closed, innermost first
