"""Which of a glTF file's animations the document holds, and the others it could hold instead: the
editor's File > Animation menu re-opens the file with another (``optimo-rt --animation NAME`` chooses one
at launch). Files of other formats have one motion: no choice. Any thread."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from optimo_rt.io.gltf import animation_names, is_gltf_path


@dataclass(frozen=True)
class Animations:
    """A document's file and its animations' names, in the file's order; ``chosen``: the one read."""

    source: Path | None = None
    names: tuple[str, ...] = ()
    chosen: str | None = None

    @classmethod
    def of(cls, path: Path, asked: str | None) -> Animations:
        """The animations of the file at ``path`` (read again: its names only), ``asked`` the one read
        (None: the first). A non-glTF file, or a glTF with one animation or none, offers no choice."""
        if not is_gltf_path(str(path)):
            return cls()
        names = tuple(animation_names(path))
        if len(names) < 2:
            return cls()
        return cls(path, names, asked if asked in names else names[0])

    def choice(self) -> bool:
        """Whether there is another animation to choose."""
        return self.source is not None and len(self.names) > 1
