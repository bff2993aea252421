"""A test-side driver for the headless editor: where each widget was drawn and what text the windows
showed, found by wrapping imgui's own calls (the product records nothing for its tests).

    with Items() as items:
        gui.frame(draw)
    gui.click(draw, items["Stop"])
    assert any("nan" in t for t in items.texts)

A widget is found by its label without the ``##id`` part, or by its ``##id`` (``items["##reg"]``);
the latest frame's position wins.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from types import TracebackType
from typing import Any

from imgui_bundle import imgui

WIDGETS = ("button", "small_button", "slider_float", "slider_int", "drag_float", "checkbox", "selectable",
           "menu_item", "begin_menu", "input_text", "input_text_with_hint", "input_float", "begin_combo",
           "color_button", "radio_button")  # fmt: skip
TEXTS = ("text", "text_wrapped", "text_disabled", "text_colored", "bullet_text", "text_unformatted",
         "set_tooltip")  # fmt: skip


class Items:
    """Records, while entered, every widget's centre by label and every text drawn."""

    def __init__(self) -> None:
        self.at: dict[str, tuple[float, float]] = {}
        self.texts: list[str] = []
        self.text_boxes: dict[str, tuple[float, float, float, float]] = {}  # text -> (x0, y0, x1, y1)
        self._saved: dict[str, Callable[..., Any]] = {}

    def __enter__(self) -> Items:
        for name in WIDGETS:
            self._wrap(name, self._widget)
        for name in TEXTS:
            self._wrap(name, self._text)
        return self

    def __exit__(self, *exc: type[BaseException] | BaseException | TracebackType | None) -> None:
        for name, fn in self._saved.items():
            setattr(imgui, name, fn)
        self._saved.clear()

    def __getitem__(self, label: str) -> tuple[float, float]:
        return self.at[label]

    def __contains__(self, label: str) -> bool:
        return label in self.at

    def clear(self) -> None:
        """Forget what was drawn (call before the frame whose items are wanted)."""
        self.at.clear()
        self.texts.clear()
        self.text_boxes.clear()

    def _wrap(self, name: str, record: Callable[[str, tuple[Any, ...]], None]) -> None:
        real = getattr(imgui, name)
        self._saved[name] = real

        @functools.wraps(real)
        def wrapped(*args: Any, **kwargs: Any) -> Any:
            out = real(*args, **kwargs)
            record(name, args)
            return out

        setattr(imgui, name, wrapped)

    def _widget(self, name: str, args: tuple[Any, ...]) -> None:
        if not args or not isinstance(args[0], str):
            return
        label = args[0]
        lo, hi = imgui.get_item_rect_min(), imgui.get_item_rect_max()
        centre = ((lo.x + hi.x) / 2, (lo.y + hi.y) / 2)
        shown, _, ident = label.partition("##")
        if shown:
            self.at[shown] = centre
        if ident:
            self.at["##" + ident] = centre

    def _text(self, name: str, args: tuple[Any, ...]) -> None:
        text = next((a for a in args if isinstance(a, str)), None)
        if text is not None:
            self.texts.append(text)
            if name != "set_tooltip":  # a tooltip is no item of the window
                lo, hi = imgui.get_item_rect_min(), imgui.get_item_rect_max()
                self.text_boxes[text] = (lo.x, lo.y, hi.x, hi.y)
