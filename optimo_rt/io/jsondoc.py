"""Reading JSON documents with errors that name the file and the place (a JSON path)."""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from optimo_rt.errors import InputError


def load_json(path: str | Path, text: str | None = None) -> Any:
    """Parse a JSON file; malformed or truncated text becomes an :class:`InputError` with line and column."""
    source = str(path)
    if text is None:
        try:
            text = Path(path).read_text(encoding="utf-8")
        except FileNotFoundError:
            raise InputError(source, "", "no such file") from None
        except IsADirectoryError:
            raise InputError(source, "", "is a directory, not a file") from None
        except UnicodeDecodeError as e:
            raise InputError(source, f"byte {e.start}", "not UTF-8 text") from None
        except OSError as e:
            raise InputError(source, "", e.strerror or str(e)) from None
    try:
        return json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as e:
        raise InputError(source, f"line {e.lineno} column {e.colno}", f"malformed JSON: {e.msg}") from None
    except ValueError as e:
        raise InputError(source, _constant_place(text), str(e)) from None


def _constant_place(text: str) -> str:
    m = re.search(r"-?\b(NaN|Infinity)\b", text)
    if m is None:
        return ""
    line = text.count("\n", 0, m.start()) + 1
    column = m.start() - (text.rfind("\n", 0, m.start()) + 1) + 1
    return f"line {line} column {column}"


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not a number a scene may hold")


@dataclass(frozen=True)
class Node:
    """A value inside a JSON document, with its path for error messages."""

    value: Any
    source: str
    path: str = ""

    def fail(self, message: str) -> InputError:
        return InputError(self.source, self.path or "(top level)", message)

    def _child_path(self, key: str | int) -> str:
        if isinstance(key, int):
            return f"{self.path}[{key}]"
        return f"{self.path}.{key}" if self.path else key

    def obj(self) -> dict[str, Any]:
        if not isinstance(self.value, dict):
            raise self.fail(f"expected an object, got {_kind(self.value)}")
        return self.value

    def has(self, key: str) -> bool:
        return key in self.obj()

    def get(self, key: str) -> Node:
        d = self.obj()
        if key not in d:
            raise self.fail(f"missing field {key!r}")
        return Node(d[key], self.source, self._child_path(key))

    def get_or(self, key: str, default: Any) -> Node:
        d = self.obj()
        return Node(d.get(key, default), self.source, self._child_path(key))

    def items(self) -> list[Node]:
        if not isinstance(self.value, list):
            raise self.fail(f"expected a list, got {_kind(self.value)}")
        return [Node(v, self.source, self._child_path(i)) for i, v in enumerate(self.value)]

    def number(self) -> float:
        v = self.value
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.fail(f"expected a number, got {_kind(v)}")
        if not math.isfinite(v):
            raise self.fail(f"expected a finite number, got {v}")
        return float(v)

    def positive(self) -> float:
        v = self.number()
        if v <= 0:
            raise self.fail(f"must be positive, got {v}")
        return v

    def integer(self) -> int:
        v = self.number()
        if v != int(v):
            raise self.fail(f"expected a whole number, got {v}")
        return int(v)

    def string(self) -> str:
        if not isinstance(self.value, str):
            raise self.fail(f"expected a string, got {_kind(self.value)}")
        return self.value

    def vector(self, n: int) -> tuple[float, ...]:
        items = self.items()
        if len(items) != n:
            raise self.fail(f"expected {n} numbers, got {len(items)}")
        return tuple(i.number() for i in items)


def _kind(v: Any) -> str:
    if v is None:
        return "null"
    return {dict: "an object", list: "a list", str: "a string", bool: "a boolean"}.get(
        type(v), type(v).__name__
    )
