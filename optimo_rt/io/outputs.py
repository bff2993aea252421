"""The command line's output files, checked before any work starts and written together at the end.

An output may not be one of the command's inputs nor any file an input reads (:func:`files_read`: a
glTF's external buffers and images, a scene's character file and its buffers and images; compared as
files, through symbolic and hard links) nor another output of the same command; it may not be empty; its
directory must exist and accept a new file. Errors name the option and the path as the user gave them.
:func:`write_outputs` stages every output beside its target first and renames them into place only
when all are on disk, so a failing ``--summary-json`` never leaves ``-o`` written.
"""

from __future__ import annotations

import contextlib
import json
import os
import struct
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from optimo_rt.errors import InputError
from optimo_rt.io.atomic import StagedWrite, stage_bytes, temp_name, write_target
from optimo_rt.io.scenes import BUILTIN_PREFIX


@dataclass(frozen=True)
class Output:
    option: str  # "-o", "--summary-json", "OUTPUT" (a positional argument)
    path: str  # as the user gave it
    folder: bool = False  # a directory the command fills (render's PNG sequence); made if missing


def same_file(a: str | os.PathLike[str], b: str | os.PathLike[str]) -> bool:
    """Whether two paths name one file: the same inode where both exist, else the same resolved path."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.realpath(a) == os.path.realpath(b)


def _inputs(paths: Sequence[str | os.PathLike[str] | None]) -> list[str]:
    return [os.fspath(p) for p in paths if p is not None and not os.fspath(p).startswith(BUILTIN_PREFIX)]


def files_read(path: str) -> list[str]:
    """Every file reading ``path`` reads: the file itself, a glTF's external buffers and images, a native
    scene's character file (and the files it reads). The one definition of "an input" every command's
    outputs are checked against. A file that cannot be parsed here is just itself (its reader will say
    what is wrong with it)."""
    from optimo_rt.io.gltf import external_file, external_uris, is_gltf_path

    out = [path]
    if is_gltf_path(path):
        out += [os.fspath(external_file(path, uri)) for uri in external_uris(_gltf_json(path))]
    elif path.lower().endswith(".json"):
        character = _native_character(path)
        if character is not None:
            out += files_read(character)
    return out


_PEEK_BYTES = 64 << 20  # a document larger than this is not looked into for the files it names


def _gltf_json(path: str) -> object:
    """A glTF's JSON (a .gltf, or a .glb's JSON chunk), or None where it cannot be read."""
    try:
        with open(path, "rb") as f:
            head = f.read(20)
            if head[:4] == b"glTF" and len(head) == 20:
                length, kind = struct.unpack("<II", head[12:20])
                text = f.read(min(length, _PEEK_BYTES)) if kind == 0x4E4F534A else b""
            else:
                text = head + f.read(_PEEK_BYTES)
        return json.loads(text.decode("utf-8"))
    except (OSError, ValueError, RecursionError, struct.error):
        return None


def _native_character(path: str) -> str | None:
    """The character file a native scene names (resolved as its reader does), or None."""
    from optimo_rt.io.native import character_path, looks_like_native

    try:
        if not os.path.isfile(path) or os.path.getsize(path) > _PEEK_BYTES:
            return None
        with open(path, encoding="utf-8") as f:
            doc = json.load(f)
    except (OSError, ValueError, RecursionError):
        return None
    character = doc.get("character") if looks_like_native(doc) else None
    stored = character.get("gltf") if isinstance(character, dict) else None
    return character_path(stored, path) if isinstance(stored, str) and stored else None


def check_outputs(outputs: Sequence[Output], inputs: Sequence[str | os.PathLike[str] | None]) -> None:
    """Refuse, before any work, an output that would destroy an input or another output, or that cannot
    be written (:class:`InputError`). ``inputs`` may hold ``None`` and ``builtin:`` names (skipped)."""
    files = _inputs(inputs)
    for n, out in enumerate(outputs):
        if out.path == "":
            raise InputError(out.option, '""', "an empty path: name the file to write")
        for given in [] if out.folder else files:  # a folder's files are new ones (frame_....png)
            for read in files_read(given):
                if same_file(out.path, read):
                    if read != given:
                        what = f"read by the input {given} ({read})"
                    else:
                        what = "an input" if out.path == given else f"the same file as the input {given}"
                    message = f"is {what}: writing it would destroy the input; choose another name"
                    raise InputError(out.option, out.path, message)
        for other in outputs[:n]:
            if same_file(out.path, other.path):
                message = f"is also {other.option}: one would overwrite the other; choose another name"
                raise InputError(out.option, out.path, message)
        if out.folder:
            _check_folder(out)
        else:
            _check_file(out)


def _check_file(out: Output) -> None:
    target, direct = write_target(out.path)
    if target.is_dir():
        raise InputError(out.option, out.path, "is a directory: name a file")
    if direct:
        if not os.access(target, os.W_OK):
            raise InputError(out.option, out.path, "cannot be written (permission denied)")
        return
    given_dir = os.path.dirname(out.path) or "."
    directory = target.parent
    shown = given_dir if Path(given_dir).resolve() == directory.resolve() else str(directory)
    if not directory.is_dir():
        what = "is not a directory" if directory.exists() else "does not exist"
        raise InputError(out.option, out.path, f"the directory {shown} {what}")
    _probe(out, directory, target, shown)


def _check_folder(out: Output) -> None:
    folder = Path(out.path)
    if folder.exists() and not folder.is_dir():
        raise InputError(out.option, out.path, "is a file, not a directory")
    existing = folder
    while not existing.exists():
        if existing.parent == existing:
            break
        existing = existing.parent
    if not existing.is_dir():
        raise InputError(out.option, out.path, f"{existing} is not a directory")
    _probe(out, existing, folder / "frame", str(existing))


def _probe(out: Output, directory: Path, target: Path, shown: str) -> None:
    """Create and remove a file where the output will go: the one test that needs no guessing about
    permissions, read-only file systems or quotas."""
    try:
        fd, tmp = tempfile.mkstemp(prefix=temp_name(target), dir=directory)
    except OSError as e:
        raise InputError(out.option, out.path, f"cannot write in {shown}: {e.strerror or e}") from None
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(tmp)


def write_outputs(writes: Sequence[tuple[Output, bytes]]) -> None:
    """Write every output, or none: all are staged on disk before the first is renamed into place."""
    staged: list[StagedWrite] = []
    try:
        for out, data in writes:
            try:
                staged.append(stage_bytes(out.path, data))
            except OSError as e:
                raise InputError(out.option, out.path, f"cannot write: {e.strerror or e}") from None
        for (out, _), s in zip(writes, staged, strict=True):
            try:
                s.commit()
            except OSError as e:
                raise InputError(out.option, out.path, f"cannot write: {e.strerror or e}") from None
    finally:
        for s in staged:
            s.discard()
