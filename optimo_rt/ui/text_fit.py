"""Text fitted to the width it has (imgui measures it): one line clipped with an ellipsis, the full
text kept for a tooltip; or wrapped at the window's right edge. UI thread only."""

from __future__ import annotations

from imgui_bundle import imgui

ELLIPSIS = "..."  # the default font has no single-glyph ellipsis


def clip_text(text: str, width: float) -> str:
    """``text`` when it fits in ``width`` pixels, else its longest prefix that fits with an ellipsis."""
    if imgui.calc_text_size(text).x <= width:
        return text
    lo, hi = 0, len(text)  # the longest prefix (plus the ellipsis) within width: binary search
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if imgui.calc_text_size(text[:mid].rstrip() + ELLIPSIS).x <= width:
            lo = mid
        else:
            hi = mid - 1
    return text[:lo].rstrip() + ELLIPSIS


def fitted_text(text: str, width: float) -> bool:
    """Draw ``text`` on one line within ``width`` pixels; clipped, its full text is the item's tooltip.
    Whether it was clipped."""
    shown = clip_text(text, width)
    imgui.text(shown)
    if shown != text:
        imgui.set_item_tooltip(text)
    return shown != text


def wrapped_disabled(text: str) -> None:
    """Greyed text wrapped at the window's right edge (imgui wraps only its plain text_wrapped)."""
    imgui.push_text_wrap_pos(0.0)
    imgui.text_disabled(text)
    imgui.pop_text_wrap_pos()


def wrapped_colored(colour: imgui.ImVec4, text: str) -> None:
    """Coloured text wrapped at the window's right edge."""
    imgui.push_text_wrap_pos(0.0)
    imgui.text_colored(colour, text)
    imgui.pop_text_wrap_pos()


def checkbox_wrapped(label: str, value: bool) -> tuple[bool, bool]:
    """A checkbox whose label wraps at the window's right edge (imgui's own label never wraps)."""
    changed, value = imgui.checkbox(f"##{label}", value)
    imgui.same_line()
    imgui.text_wrapped(label)
    return changed, value
