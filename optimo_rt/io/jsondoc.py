"""Reading JSON documents with errors that name the file and the place (a JSON path)."""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from optimo_rt.errors import InputError
from optimo_rt.io.names import text_problem

# Nesting is refused past this depth (an OptiMo joint tree nests two levels per joint: a 5,000-joint
# chain still reads); documents nested deeper than the C parser's recursion allows are read iteratively.
MAX_DEPTH = 10_000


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
        try:
            return json.loads(text, parse_constant=_reject_constant, parse_int=_whole_number)
        except RecursionError:  # deeper than the C parser goes: measure, then read it without recursion
            depth, deepest = _nesting(text)
            if depth > MAX_DEPTH:
                where = _place(text, deepest)
                raise InputError(source, where, f"nested deeper than {MAX_DEPTH} levels") from None
            return _loads_deep(text)
    except json.JSONDecodeError as e:
        raise InputError(source, f"line {e.lineno} column {e.colno}", f"malformed JSON: {e.msg}") from None
    except ValueError as e:
        raise InputError(source, _constant_place(text) or _long_number_place(text), str(e)) from None


# An integer longer than this many digits is past any float (1.8e308) and every bound a scene keeps.
_MAX_DIGITS = 309


def _whole_number(token: str) -> int:
    """An integer token as an int; one longer than any float is an error (before Python's own limit on
    converting digits, whose message names no place)."""
    if len(token.lstrip("-")) > _MAX_DIGITS:
        raise ValueError(f"an integer of {len(token.lstrip('-'))} digits is too large for a number")
    return int(token)


_LARGEST_INT = int(1.7976931348623157e308)  # past it an int converts to no float (OverflowError)


def _long_number_place(text: str) -> str:
    m = re.search(rf"\d{{{_MAX_DIGITS + 1}}}", text)
    return "" if m is None else _place(text, m.start())


def _constant_place(text: str) -> str:
    m = re.search(r"-?\b(NaN|Infinity)\b", text)
    return "" if m is None else _place(text, m.start())


def _place(text: str, at: int) -> str:
    line = text.count("\n", 0, at) + 1
    column = at - (text.rfind("\n", 0, at) + 1) + 1
    return f"line {line} column {column}"


_STRING = re.compile(r'"(?:[^"\\]|\\.)*"')


def _nesting(text: str) -> tuple[int, int]:
    """The deepest nesting of brackets outside strings, and the offset where it first passes
    ``MAX_DEPTH`` (or, below that, where the deepest level is reached)."""
    if "[" not in text and "{" not in text:
        return 0, 0
    blanked = _STRING.sub(lambda m: " " * len(m.group()), text).encode("utf-8")
    raw = np.frombuffer(blanked, dtype=np.uint8)  # brackets are ASCII: never part of a multi-byte character
    step = (raw == ord("[")).astype(np.int8) + (raw == ord("{"))
    step -= (raw == ord("]")).astype(np.int8) + (raw == ord("}"))
    depth = np.cumsum(step, dtype=np.int32)
    deepest = int(np.argmax(depth))
    at = int(np.argmax(depth > MAX_DEPTH)) if depth[deepest] > MAX_DEPTH else deepest  # where it passes
    return int(depth[deepest]), len(blanked[:at].decode("utf-8", errors="ignore"))


_TOKEN = re.compile(
    r'\s*(?:(?P<punct>[\[\]{},:])|(?P<string>"(?:[^"\\\x00-\x1f]|\\.)*")'
    r"|(?P<number>-?(?:0|[1-9]\d*)(?:\.\d+)?(?:[eE][-+]?\d+)?)|(?P<word>true|false|null|NaN|-?Infinity))"
)
_WORDS: dict[str, Any] = {"true": True, "false": False, "null": None}


def _loads_deep(text: str) -> Any:
    """``json.loads`` without recursion (for deeply nested documents); same values, same errors."""

    def fail(at: int, msg: str) -> json.JSONDecodeError:
        return json.JSONDecodeError(msg, text, at)

    def tokens() -> Iterator[tuple[str, Any, int]]:
        pos, end = 0, len(text)
        while True:
            m = _TOKEN.match(text, pos)
            if m is None:
                rest = text[pos:].strip()
                if not rest:
                    return
                raise fail(len(text) - len(text[pos:].lstrip()), "Expecting value")
            pos = m.end()
            kind = m.lastgroup or ""
            value = m.group(kind)
            if kind == "word" and value not in _WORDS:
                _reject_constant(value.lstrip("-"))
            yield kind, value, m.start(kind)
            if pos >= end:
                return

    stack: list[Any] = []  # open containers
    keys: list[str | None] = []  # the pending key of each open object
    result: Any = None
    have_result = False
    expect = "value"  # "value", "key", "colon", "comma"
    for kind, tok, at in tokens():
        if have_result:
            raise fail(at, "Extra data")
        if expect == "colon":
            if tok != ":" or kind != "punct":
                raise fail(at, "Expecting ':' delimiter")
            expect = "value"
            continue
        if expect == "comma":
            top = stack[-1]
            if kind == "punct" and tok == ",":
                expect = "key" if isinstance(top, dict) else "value"
                continue
            if kind == "punct" and tok == ("}" if isinstance(top, dict) else "]"):
                value = stack.pop()
                keys.pop()
            else:
                raise fail(at, "Expecting ',' delimiter")
        elif expect == "key":
            if kind == "string":
                keys[-1] = json.loads(tok)
                expect = "colon"
                continue
            if kind == "punct" and tok == "}" and not stack[-1]:
                value = stack.pop()
                keys.pop()
            else:
                raise fail(at, "Expecting property name enclosed in double quotes")
        elif kind == "punct" and tok in "[{":
            stack.append({} if tok == "{" else [])
            keys.append(None)
            expect = "key" if tok == "{" else "value"
            continue
        elif kind == "punct" and tok == "]" and stack and isinstance(stack[-1], list) and not stack[-1]:
            value = stack.pop()
            keys.pop()
        elif kind == "punct":
            raise fail(at, "Expecting value")
        elif kind == "string":
            value = json.loads(tok)
        elif kind == "number":
            value = json.loads(tok, parse_int=_whole_number)
        else:
            value = _WORDS[tok]
        # a complete value: into its container, or the document
        if not stack:
            result, have_result = value, True
            continue
        top = stack[-1]
        if isinstance(top, dict):
            top[keys[-1]] = value
        else:
            top.append(value)
        expect = "comma"
    if not have_result:
        raise fail(len(text), "Expecting value")
    return result


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not a number a scene may hold")


def dumps_json(doc: Any, indent: int | None, sort_keys: bool = False) -> str:
    """``json.dumps(doc, indent=indent, sort_keys=sort_keys)`` without recursion (a 1,000-joint OptiMo
    chain nests 2,000 levels deep); the same text."""
    out: list[str] = []
    # open containers: [items left, closing bracket, depth, whether an item was written]
    stack: list[list[Any]] = []

    def begin(value: Any, depth: int) -> None:
        if isinstance(value, dict) and value:
            items = sorted(value.items()) if sort_keys else list(value.items())
            out.append("{")
            stack.append([iter(items), "}", depth + 1, False])
        elif isinstance(value, (list, tuple)) and value:
            out.append("[")
            stack.append([iter((None, v) for v in value), "]", depth + 1, False])
        else:
            out.append(json.dumps(value))

    begin(doc, 0)
    while stack:
        top = stack[-1]
        item = next(top[0], None)
        if item is None:
            stack.pop()
            out.append(top[1] if indent is None else "\n" + " " * (indent * (top[2] - 1)) + top[1])
            continue
        if indent is None:
            out.append(", " if top[3] else "")
        else:
            out.append(("," if top[3] else "") + "\n" + " " * (indent * top[2]))
        top[3] = True
        key, value = item
        if key is not None:
            out.append(json.dumps(key) + ": ")
        begin(value, top[2])
    return "".join(out)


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
        if isinstance(v, int) and abs(v) > _LARGEST_INT:
            raise self.fail("expected a finite number, got an integer too large for one")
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
        problem = text_problem(self.value)
        if problem:
            raise self.fail(problem)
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
