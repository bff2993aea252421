"""The joint hierarchy window: joints and IK handles as a tree; the selection chooses the curves
shown and the joints the optimizer may change; a regularization weight per joint. UI thread only."""

from __future__ import annotations

from dataclasses import replace

from imgui_bundle import imgui

from optimo_rt.ui.state import EditorState

MAX_JOINT_WEIGHT = 100.0
WEIGHT_PX = 80.0  # the weight column, always in view (a 0-100 log slider: 64 px was too coarse)


def _joint_weight(state: EditorState, name: str) -> None:
    w = state.weights.joint_regularization.get(name, 0.0)
    imgui.set_next_item_width(-1)
    changed, value = imgui.slider_float(
        f"##reg_{name}", w, 0.0, MAX_JOINT_WEIGHT, "%.1f", imgui.SliderFlags_.logarithmic
    )
    if changed:
        joint_reg = dict(state.weights.joint_regularization)
        if value > 0:
            joint_reg[name] = value
        else:
            joint_reg.pop(name, None)
        state.set_weights(replace(state.weights, joint_regularization=joint_reg))


def gui_hierarchy(state: EditorState) -> None:
    scene = state.document.scene
    rig = scene.rig
    animated = {r.owner_name(rig) for r in scene.channel_refs() if scene.channel(r).animated}
    ik = {rig.joints[i].name for i in rig.ik_joints()}
    imgui.text_disabled("select: curves shown and joints optimized")
    if imgui.small_button("all"):
        state.view.selected = set(animated)
    imgui.same_line()
    if imgui.small_button("none"):
        state.view.selected = set()

    # the weight column first and frozen, so long names never push it out of sight; names whole: the
    # joint column fits its widest name and scrolls sideways under the weights when the panel is narrow
    table_flags = (
        imgui.TableFlags_.row_bg
        | imgui.TableFlags_.borders_inner_v
        | imgui.TableFlags_.scroll_x
        | imgui.TableFlags_.scroll_y
        | imgui.TableFlags_.sizing_fixed_fit
    )
    imgui.push_style_var(imgui.StyleVar_.indent_spacing, 12.0)  # deep rigs (the Fox: 12 levels) fit
    if not imgui.begin_table("##joints", 2, table_flags):
        imgui.pop_style_var()
        return
    imgui.table_setup_scroll_freeze(1, 1)
    imgui.table_setup_column(
        "weight", imgui.TableColumnFlags_.width_fixed | imgui.TableColumnFlags_.indent_disable, WEIGHT_PX
    )
    imgui.table_setup_column(
        "joint", imgui.TableColumnFlags_.width_fixed | imgui.TableColumnFlags_.indent_enable
    )
    imgui.table_headers_row()

    children: list[list[int]] = [[] for _ in rig.joints]
    for i, j in enumerate(rig.joints):
        if j.parent >= 0:
            children[j.parent].append(i)
    # depth first without recursion (a rope or a tail can be a chain of thousands of joints):
    # a joint index draws its row, -1 closes the tree node opened before its children
    todo = [i for i in reversed(range(len(rig.joints))) if rig.joints[i].parent < 0]
    while todo:
        i = todo.pop()
        if i < 0:
            imgui.tree_pop()
            continue
        j = rig.joints[i]
        imgui.table_next_row()
        imgui.table_next_column()
        if j.name in animated:
            _joint_weight(state, j.name)
        imgui.table_next_column()
        kids = children[i]
        # the arrow opens and closes a subtree; a click on the name only selects
        flags = (
            imgui.TreeNodeFlags_.default_open
            | imgui.TreeNodeFlags_.open_on_arrow
            | imgui.TreeNodeFlags_.span_avail_width
        )
        if not kids:
            flags |= imgui.TreeNodeFlags_.leaf
        if j.name in state.view.selected:
            flags |= imgui.TreeNodeFlags_.selected
        label = j.name + ("  (IK)" if j.name in ik else "")
        opened = imgui.tree_node_ex(f"{label}##{i}", flags)
        if imgui.is_item_hovered():
            imgui.set_tooltip(label)
        if imgui.is_item_clicked() and not imgui.is_item_toggled_open() and j.name in animated:
            _toggle(state, j.name)
        if opened:
            todo.append(-1)
            todo.extend(reversed(kids))

    for h in rig.ik_handles:
        imgui.table_next_row()
        imgui.table_next_column()
        _joint_weight(state, h.name)
        imgui.table_next_column()
        selected = h.name in state.view.selected
        clicked, _ = imgui.selectable(f"IK {h.name}: {h.root} -> {h.end_effector}", selected)
        if clicked:
            _toggle(state, h.name)
    imgui.end_table()
    imgui.pop_style_var()


def _toggle(state: EditorState, name: str) -> None:
    io = imgui.get_io()
    if io.key_ctrl or io.key_shift:
        state.view.selected ^= {name}
    else:
        state.view.selected = {name} if state.view.selected != {name} else set()
