"""The character a scene is drawn with: its glTF mesh, or one generated from the rig."""

from __future__ import annotations

from optimo_rt.io.gltf import character_from_gltf
from optimo_rt.model.character import CharacterMesh, generated_character
from optimo_rt.model.scene import Scene


def load_character(scene: Scene) -> tuple[CharacterMesh, list[str]]:
    if scene.character is None:
        return generated_character(scene.rig), []
    return character_from_gltf(scene.character.path, scene.rig, scene.character.skin)
