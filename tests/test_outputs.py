"""Output paths: never an input, checked before the run, written together, through links, cleaned up."""

from __future__ import annotations

import json
import os
import signal
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from optimo_rt.cli import main
from optimo_rt.errors import InputError
from optimo_rt.io.atomic import TEMP_MARK, write_bytes_atomic
from optimo_rt.io.outputs import Output, write_outputs
from optimo_rt.io.scenes import load_scene, save_scene
from optimo_rt.model.builtin import waving

OPTIMIZE = ["optimize", "--max-evals", "15", "-q"]


@pytest.fixture
def scene_file(tmp_path: Path) -> Path:
    path = tmp_path / "w.json"
    save_scene(waving(), path)
    return path


def _error_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("optimo-rt: error: ") and TEMP_MARK not in lines[0]
    return lines[0]


def _alias(scene_file: Path, how: str) -> Path:
    """The scene itself, or another name for the same file."""
    if how == "same":
        return scene_file
    other = scene_file.with_name(f"{how}.json")
    if how == "symlink":
        other.symlink_to(scene_file.name)
    else:
        os.link(scene_file, other)
    return other


@pytest.mark.parametrize("how", ["same", "symlink", "hardlink"])
@pytest.mark.parametrize(
    "command",
    [
        ["render", "{scene}", "-o", "{out}"],
        [*OPTIMIZE, "{scene}", "-o", "{out}"],
        [*OPTIMIZE, "{scene}", "--summary-json", "{out}"],
        ["convert", "{scene}", "{out}"],
    ],
)
def test_an_output_that_is_the_input_is_refused(
    scene_file: Path, how: str, command: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    before = scene_file.read_bytes()
    out = _alias(scene_file, how)
    args = [w.format(scene=scene_file, out=out) for w in command]
    assert main(args) == 2
    line = _error_line(capsys)
    assert "would destroy the input" in line
    assert ("is an input" if how == "same" else f"is the same file as the input {scene_file}") in line
    assert scene_file.read_bytes() == before
    assert os.readlink(out) == "w.json" if how == "symlink" else not out.is_symlink()


def test_summary_equal_to_the_output_is_refused(
    scene_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out.json"
    assert main([*OPTIMIZE, str(scene_file), "-o", str(out), "--summary-json", str(out)]) == 2
    assert "--summary-json" in _error_line(capsys) and not out.exists()


@pytest.mark.parametrize(
    "command",
    [
        [*OPTIMIZE, "{scene}", "-o", ""],
        [*OPTIMIZE, "{scene}", "--summary-json", ""],
        ["render", "{scene}", "-o", ""],
        ["convert", "{scene}", ""],
    ],
)
def test_an_empty_output_path_is_an_error(
    scene_file: Path, command: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    files = sorted(os.listdir(scene_file.parent))
    assert main([w.format(scene=scene_file) for w in command]) == 2
    assert "an empty path" in _error_line(capsys)
    assert sorted(os.listdir(scene_file.parent)) == files


@pytest.mark.parametrize("option", ["-o", "--summary-json"])
def test_a_missing_directory_is_found_before_the_run(
    scene_file: Path, tmp_path: Path, option: str, capsys: pytest.CaptureFixture[str]
) -> None:
    given = str(tmp_path / "no-such-dir" / "out.json")
    assert main(["optimize", "--max-evals", "15", str(scene_file), option, given]) == 2
    captured = capsys.readouterr()
    assert captured.err.splitlines() == [
        f"optimo-rt: error: {option}: {given}: the directory {tmp_path / 'no-such-dir'} does not exist"
    ]
    assert "evaluations" not in captured.err + captured.out  # no progress line: the run never started


def test_a_directory_that_takes_no_file_is_found_before_the_run(
    scene_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # /proc accepts no new file, for root too (a chmod'ed directory would not stop root)
    assert main(["optimize", str(scene_file), "-o", "/proc/optimo-rt-test.json"]) == 2
    line = _error_line(capsys)
    assert line.startswith("optimo-rt: error: -o: /proc/optimo-rt-test.json: cannot write in /proc")


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into a read-only directory; /proc covers root")
def test_a_read_only_directory_is_found_before_the_run(
    scene_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        assert main(["optimize", str(scene_file), "-o", str(locked / "out.json")]) == 2
        assert "cannot write in" in _error_line(capsys)
    finally:
        locked.chmod(0o755)


def test_a_summary_that_fails_late_leaves_no_output(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The summary's directory vanishes after the checks (a plugin removes it while loading): the run
    ends with the one-line error and neither file, nor a temporary file, is left."""
    late = tmp_path / "late"
    late.mkdir()
    plugin = tmp_path / "remover.py"
    plugin.write_text(
        "import os\nfrom optimo_rt.plugins import register_term\n"
        f"os.rmdir({str(late)!r})\nregister_term('nothing', lambda ctx: 0 * ctx.times)\n"
    )
    out = tmp_path / "out.json"
    code = main([*OPTIMIZE, "builtin:waving", "--plugin", str(plugin), "-o", str(out),
                 "--summary-json", str(late / "summary.json")])  # fmt: skip
    assert code == 2
    assert _error_line(capsys).startswith(f"optimo-rt: error: --summary-json: {late / 'summary.json'}: ")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["remover.py"]


def test_write_outputs_writes_all_or_none(tmp_path: Path) -> None:
    first = tmp_path / "first.json"
    first.write_text("old")
    with pytest.raises(InputError, match="missing"):
        write_outputs(
            [(Output("-o", str(first)), b"new"), (Output("--x", str(tmp_path / "missing" / "y")), b"")]
        )
    assert first.read_text() == "old" and sorted(os.listdir(tmp_path)) == ["first.json"]
    write_outputs([(Output("-o", str(first)), b"new"), (Output("--x", str(tmp_path / "y")), b"why")])
    assert first.read_text() == "new" and (tmp_path / "y").read_text() == "why"


def test_a_symlinked_output_writes_its_target_and_keeps_the_link(scene_file: Path, tmp_path: Path) -> None:
    real = tmp_path / "real"
    real.mkdir()
    target = real / "target.json"
    target.write_text("{}")
    target.chmod(0o640)
    link = tmp_path / "link.json"
    link.symlink_to(target)
    assert main([*OPTIMIZE, str(scene_file), "-o", str(link)]) == 0
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert stat.S_IMODE(target.stat().st_mode) == 0o640
    assert load_scene(target).rig.names == waving().rig.names
    assert sorted(os.listdir(real)) == ["target.json"]


def test_a_dangling_symlink_creates_its_target(scene_file: Path, tmp_path: Path) -> None:
    link = tmp_path / "link.json"
    link.symlink_to("made.json")
    assert main(["convert", str(scene_file), str(link)]) == 0
    assert link.is_symlink() and load_scene(tmp_path / "made.json").name == waving().name


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@pytest.mark.skipif(not Path("/proc/self/fd").is_dir(), reason="needs /proc/self/fd (Linux)")
def test_proc_self_fd_1_reaches_a_pipe_or_the_redirected_file(scene_file: Path, tmp_path: Path) -> None:
    command = [sys.executable, "-m", "optimo_rt", *OPTIMIZE, str(scene_file), "-o", "/proc/self/fd/1"]
    piped = subprocess.run(command, capture_output=True, timeout=300)
    assert piped.returncode == 0, piped.stderr
    assert json.loads(piped.stdout)["format"] == "optimo-rt-scene"  # written directly into the pipe
    redirected = tmp_path / "redirected.json"
    with open(redirected, "wb") as f:
        done = subprocess.run(command, stdout=f, stderr=subprocess.PIPE, timeout=300)
    assert done.returncode == 0, done.stderr
    assert json.loads(redirected.read_text())["format"] == "optimo-rt-scene"
    assert stat.S_IMODE(redirected.stat().st_mode) == 0o666 & ~_umask()  # the file's mode, not 0600


def test_errors_name_the_given_path_not_the_temporary_file(tmp_path: Path) -> None:
    given = tmp_path / "gone" / "out.json"
    with pytest.raises(FileNotFoundError) as e:
        write_bytes_atomic(given, b"x")
    assert e.value.filename == str(given)


def test_temporaries_left_by_a_killed_process_are_cleaned_on_the_next_write(tmp_path: Path) -> None:
    out = tmp_path / "out.json"
    killed = subprocess.Popen(
        [sys.executable, "-c",
         "import os, signal, sys\nfrom optimo_rt.io.atomic import stage_bytes\n"
         "stage_bytes(sys.argv[1], b'half')\nos.kill(os.getpid(), signal.SIGKILL)\n", str(out)],
    )  # fmt: skip
    assert killed.wait(timeout=120) == -signal.SIGKILL
    (left,) = os.listdir(tmp_path)  # what the killed write left behind
    assert left.startswith(f".out.json{TEMP_MARK}{killed.pid}-")
    mine = tmp_path / f".out.json{TEMP_MARK}{os.getpid()}-live"  # a write still under way: kept
    mine.write_text("")
    other = tmp_path / f".other.json{TEMP_MARK}1-x"  # another file's: not this write's business
    other.write_text("")
    write_bytes_atomic(out, b"whole")
    assert sorted(os.listdir(tmp_path)) == sorted([mine.name, other.name, "out.json"])
    assert out.read_bytes() == b"whole"


def test_a_gltf_export_over_the_scenes_own_character_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    character = tmp_path / "character.glb"
    assert main(["convert", "builtin:waving", str(character)]) == 0
    scene = tmp_path / "scene.json"
    assert main(["convert", str(character), str(scene)]) == 0  # the scene refers to character.glb
    capsys.readouterr()
    before = character.read_bytes()
    assert main(["convert", str(scene), str(character)]) == 2
    assert "would destroy the input" in _error_line(capsys)
    assert character.read_bytes() == before


def test_a_directory_is_no_output_file_and_a_file_is_no_frame_folder(
    scene_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main([*OPTIMIZE, str(scene_file), "-o", str(tmp_path)]) == 2
    assert "is a directory: name a file" in _error_line(capsys)
    assert main(["render", str(scene_file), "-o", f"{scene_file}/"]) == 2
    assert "is a file, not a directory" in _error_line(capsys)


# -- every file an input reads is an input (issue 23) -------------------------------------------------
@pytest.fixture
def fox_gltf(tmp_path: Path) -> Path:
    """The sample Fox as .gltf with its external Fox.bin and Texture.png, copied where it may be hurt."""
    from tests.conftest import shared_file

    source = shared_file("gltf/Fox/glTF/Fox.gltf").parent
    folder = tmp_path / "fox"
    folder.mkdir()
    for name in ("Fox.gltf", "Fox.bin", "Texture.png"):
        (folder / name).write_bytes((source / name).read_bytes())
    return folder / "Fox.gltf"


def _unchanged(folder: Path, before: dict[str, bytes]) -> None:
    assert {p.name: p.read_bytes() for p in folder.iterdir() if p.name in before} == before


@pytest.mark.parametrize(
    ("argv", "hurt"),
    [
        (["convert", "Fox.gltf", "Fox.bin", "--format", "gltf"], "Fox.bin"),
        (["convert", "Fox.gltf", "./Texture.png", "--format", "gltf"], "Texture.png"),
        (["render", "Fox.gltf", "-o", "Texture.png", "--size", "32x32", "--frames", "1"], "Texture.png"),
        (["optimize", "Fox.gltf", "-q", "--max-evals", "2", "--summary-json", "Fox.bin"], "Fox.bin"),
        (["info", "Fox.gltf"], None),  # reads only
    ],
)
def test_a_gltf_inputs_buffer_and_texture_are_inputs(
    fox_gltf: Path, argv: list[str], hurt: str | None, capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:  # fmt: skip
    monkeypatch.chdir(fox_gltf.parent)
    before = {p.name: p.read_bytes() for p in fox_gltf.parent.iterdir()}
    rc = main(argv)
    err = capsys.readouterr().err
    _unchanged(fox_gltf.parent, before)
    if hurt is None:
        assert rc == 0, err
        return
    assert rc == 2
    line = [ln for ln in err.splitlines() if "error:" in ln]
    assert len(line) == 1 and hurt in line[0] and "read by the input Fox.gltf" in line[0], err


def test_a_scenes_character_is_an_input_and_travels_with_the_scene(
    fox_gltf: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """convert sub2/Fox.gltf sub2/fox.json, then use fox.json from inside sub2, from elsewhere and after
    moving the folder; every write onto the character or its buffers is refused."""
    monkeypatch.chdir(tmp_path)
    sub = fox_gltf.parent
    assert main(["convert", f"{sub.name}/Fox.gltf", f"{sub.name}/fox.json"]) == 0
    stored = json.loads((sub / "fox.json").read_text())["character"]["gltf"]
    assert stored == "Fox.gltf"  # relative to the scene file: the two travel together
    before = {p.name: p.read_bytes() for p in sub.iterdir()}
    monkeypatch.chdir(sub)
    for out in ("Fox.gltf", "Fox.bin", "Texture.png"):
        assert main(["render", "fox.json", "-o", out, "--size", "32x32", "--frames", "1"]) == 2
        assert f"read by the input fox.json ({sub / out})" in capsys.readouterr().err
        assert main(["convert", "fox.json", out, "--format", "gltf"]) == 2
        assert "read by the input fox.json" in capsys.readouterr().err
    _unchanged(sub, before)
    assert main(["convert", "fox.json", str(tmp_path / "here.glb")]) == 0  # from inside the folder
    moved = tmp_path / "elsewhere" / "deeper"
    moved.parent.mkdir()
    sub.rename(moved)
    monkeypatch.chdir(tmp_path)
    assert main(["convert", "elsewhere/deeper/fox.json", "there.glb"]) == 0, capsys.readouterr().err
    (moved / "Fox.gltf").unlink()
    assert main(["convert", "elsewhere/deeper/fox.json", "gone.glb"]) == 2
    assert str(moved / "Fox.gltf") in capsys.readouterr().err  # the path tried, in full


def test_a_scene_saved_elsewhere_names_its_character_relative_to_itself(
    fox_gltf: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from optimo_rt.io.jsondoc import load_json
    from optimo_rt.io.native import scene_from_native

    scene = load_scene(fox_gltf)
    (tmp_path / "scenes").mkdir()
    save_scene(scene, tmp_path / "scenes" / "a.json")
    assert json.loads((tmp_path / "scenes" / "a.json").read_text())["character"]["gltf"] == "../fox/Fox.gltf"
    absolute = str(fox_gltf.resolve())
    doc = load_json(tmp_path / "scenes" / "a.json")
    doc["character"]["gltf"] = absolute  # an absolute path keeps working
    assert scene_from_native(doc, str(tmp_path / "scenes" / "a.json")).character.path == absolute  # type: ignore[union-attr]
    doc["character"]["gltf"] = "fox/Fox.gltf"  # a scene written before: relative to where it was written
    monkeypatch.chdir(tmp_path)
    character = scene_from_native(doc, "scenes/a.json").character
    assert character is not None and Path(character.path).resolve() == fox_gltf.resolve()
