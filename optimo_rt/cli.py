"""Command line: ``optimo-rt optimize | info`` (more subcommands join as they land).

Bad input ends with one line on stderr naming the file (or option) and the place, exit code 2, no
traceback, and no output file: outputs are written atomically and only after success.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from optimo_rt.errors import InputError, SolverError
from optimo_rt.io.atomic import write_text_atomic
from optimo_rt.io.scenes import FORMATS, load_scene, native_path, save_scene
from optimo_rt.model.builtin import DEFAULT
from optimo_rt.model.rig import POSITION_CHANNELS, ROTATION_CHANNELS
from optimo_rt.model.scene import Kernel, Scene, Weights
from optimo_rt.solver.cost import Evaluator
from optimo_rt.solver.nlopt_c import ALGORITHMS
from optimo_rt.solver.problem import build_problem
from optimo_rt.solver.session import SolverOptions, ThreadSession, check_problem_size

EXIT_INPUT = 2
COMMANDS = ("optimize", "render", "convert", "gui", "info")


def _parse_joint_reg(values: Sequence[str], scene: Scene) -> dict[str, float]:
    names = set(scene.owner_names())
    out: dict[str, float] = {}
    for item in values:
        name, sep, weight = item.partition("=")
        if not sep or not name:
            raise InputError("--joint-reg", item, "expected NAME=WEIGHT, for example left_elbow=10")
        if name not in names:
            raise InputError(
                "--joint-reg",
                item,
                f"no joint or IK handle named {name!r}; the scene has {', '.join(sorted(names))}",
            )
        out[name] = _non_negative("--joint-reg", item, weight)
    return out


def _non_negative(option: str, item: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise InputError(option, item, f"{text!r} is not a number") from None
    if not np.isfinite(value) or value < 0:
        raise InputError(option, item, f"the weight must be a finite number >= 0, got {text}")
    return value


def _parse_kernel(item: str) -> Kernel:
    center, sep, sigma = item.partition(":")
    try:
        c, s = float(center), float(sigma)
    except ValueError:
        c = s = float("nan")
    if not sep or not np.isfinite(c) or not np.isfinite(s) or s <= 0:
        raise InputError("--kernel", item, "expected CENTER:SIGMA in frames with SIGMA > 0, for example 20:3")
    return Kernel(c, s)


def _weights_from_args(args: argparse.Namespace, scene: Scene) -> Weights:
    w = scene.settings.weights
    reg = w.regularization
    if args.reg is not None:
        reg = _non_negative("--reg", str(args.reg), str(args.reg))
    joint_reg = dict(w.joint_regularization)
    joint_reg.update(_parse_joint_reg(args.joint_reg or [], scene))
    kernels = tuple(_parse_kernel(k) for k in args.kernel) if args.kernel else w.kernels
    return Weights(reg, joint_reg, kernels)


def _terms(names: Sequence[str], values: Sequence[float]) -> dict[str, float]:
    return {name: float(v) for name, v in zip(names, values, strict=True)}


def _with_terms(args: argparse.Namespace, scene: Scene) -> Scene:
    """The scene with the command line's --plugin modules loaded and --term / --torque-weight applied."""
    from optimo_rt.model.terms import parse_term
    from optimo_rt.plugins import load_plugin

    for path in getattr(args, "plugin", None) or []:
        load_plugin(path)
    settings = scene.settings
    terms = list(settings.terms)
    for item in getattr(args, "term", None) or []:
        spec = parse_term(item)
        terms = [t for t in terms if t.label != spec.label] + ([spec] if spec.weight > 0 else [])
    torque_weight = settings.torque_weight
    if getattr(args, "torque_weight", None) is not None:
        torque_weight = _non_negative("--torque-weight", str(args.torque_weight), str(args.torque_weight))
    return replace(scene, settings=replace(settings, terms=tuple(terms), torque_weight=torque_weight))


def _progress(session: ThreadSession, stream: TextIO, quiet: bool) -> None:
    interactive = stream.isatty()
    last = 0.0
    while True:
        done = session.finished(0.1)
        st = session.status()
        now = time.perf_counter()
        if not quiet and (done or interactive or now - last >= 1.0):
            line = f"evaluations {st.evaluations:6d}   best cost {st.best_total:.6g}   {st.elapsed:6.2f} s"
            stream.write(("\r" + line) if interactive else (line + "\n"))
            stream.flush()
            last = now
        if done:
            if interactive and not quiet:
                stream.write("\n")
            return


def _warn(message: str) -> None:
    sys.stderr.write(f"optimo-rt: warning: {message}\n")


def _load(args: argparse.Namespace) -> Scene:
    return load_scene(args.scene, getattr(args, "animation", None), _warn)


def _optimize_quietly(scene: Scene, weights: Weights, max_evals: int) -> Scene:
    problem = build_problem(scene)
    options = SolverOptions(max_evaluations=max_evals)
    check_problem_size(problem, options)
    session = ThreadSession(problem, weights, options)
    session.start()
    result = session.wait()
    return replace(problem.apply(result.x).with_weights(weights), original=scene.original or scene.rig)


def cmd_optimize(args: argparse.Namespace) -> int:
    scene = _with_terms(args, _load(args))
    weights = _weights_from_args(args, scene)
    if args.max_evals is not None and args.max_evals < 1:
        raise InputError("--max-evals", str(args.max_evals), "must be at least 1")
    max_evals = args.max_evals if args.max_evals is not None else scene.settings.max_evaluations
    problem = build_problem(scene)
    if problem.n == 0:
        raise InputError(args.scene, "", "nothing to optimize: no selected channel has keys")
    options = SolverOptions(algorithm=args.algorithm, max_evaluations=max_evals)
    check_problem_size(problem, options)
    session = ThreadSession(problem, weights, options)
    session.start()
    try:
        _progress(session, sys.stderr, args.quiet)
    except KeyboardInterrupt:
        session.stop()
        sys.stderr.write("\nstopping: keeping the best result so far\n")
    result = session.wait()
    before = session.history.original
    assert before is not None
    out_scene = replace(problem.apply(result.x).with_weights(weights), original=scene.original or scene.rig)
    if args.output:
        save_scene(out_scene, args.output, args.format)
    summary: dict[str, Any] = {
        "scene": str(args.scene),
        "parameters": problem.n,
        "keys": scene.key_count(),
        "samples": len(scene.sample_times()),
        "algorithm": args.algorithm,
        "evaluations": result.evaluations,
        "seconds": result.seconds,
        "cost_before": before.total,
        "cost_after": result.total,
        "terms_before": _terms(session.term_names, before.terms),
        "terms_after": _terms(session.term_names, result.terms),
        "stopped_reason": result.stopped_reason,
        "weights": {
            "regularization": weights.regularization,
            "joint_regularization": dict(weights.joint_regularization),
            "kernels": [[k.center, k.sigma] for k in weights.kernels],
        },
        "output": str(args.output) if args.output else None,
    }
    if args.summary_json:
        write_text_atomic(args.summary_json, json.dumps(summary, indent=2) + "\n")
    if not args.quiet:
        print(f"{problem.n} parameters, {result.evaluations} evaluations", end="")
        print(f" in {result.seconds:.2f} s ({result.stopped_reason})")
        print(f"cost {before.total:.6g} -> {result.total:.6g}")
        width = max(len(n) for n in session.term_names)
        for name, b, a in zip(session.term_names, before.terms, result.terms, strict=True):
            print(f"  {name:{width}s} {b:.6g} -> {a:.6g}")
        if args.output:
            print(f"wrote {args.output} ({args.format})")
    return 0


def _parse_frames(text: str | None, scene: Scene) -> np.ndarray:
    if text is None:
        return np.linspace(scene.min_frame, scene.max_frame, 8)
    parts = text.split(":")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if not 1 <= len(values) <= 3 or not all(np.isfinite(values)):
        raise InputError("--frames", text, "expected A, A:B or A:B:STEP in frames, for example 1:48:6")
    if len(values) == 1:
        return np.array(values)
    a, b = values[0], values[1]
    step = values[2] if len(values) == 3 else (b - a) / 7.0
    if step <= 0 or b < a:
        raise InputError("--frames", text, "needs A <= B and a positive STEP")
    frames = np.arange(a, b + 1e-9 * max(1.0, abs(b)), step)
    if len(frames) > 400:
        raise InputError("--frames", text, f"{len(frames)} frames: at most 400 in one picture")
    return frames


def _parse_size(text: str) -> tuple[int, int]:
    w, sep, h = text.lower().partition("x")
    try:
        size = (int(w), int(h))
    except ValueError:
        size = (0, 0)
    if not sep or not (16 <= size[0] <= 8192 and 16 <= size[1] <= 8192):
        raise InputError("--size", text, "expected WIDTHxHEIGHT in pixels, for example 640x360")
    return size


def cmd_render(args: argparse.Namespace) -> int:
    from optimo_rt.io.png import write_png
    from optimo_rt.render.characters import load_character
    from optimo_rt.render.context import standalone_context
    from optimo_rt.render.offscreen import contact_sheet, original_scene, render_frames, side_by_side

    scene = _load(args)
    frames = _parse_frames(args.frames, scene)
    size = _parse_size(args.size)
    weights = _weights_from_args(args, scene)
    original = None
    if args.compare:
        original = original_scene(scene)
        if original is None:
            original = scene
            scene = _optimize_quietly(scene, weights, args.max_evals or scene.settings.max_evaluations)
    character, warnings = load_character(scene)
    for w in warnings:
        _warn(w)
    torque = _torque_tint(scene) if args.torque else None
    ctx = standalone_context()
    images = render_frames(ctx, scene, character, frames, size, original, torque=torque)
    tiles = [img if before is None else side_by_side(before, img) for img, before in images]
    out = Path(args.output)
    if args.output.endswith(("/", os.sep)) or out.is_dir():
        out.mkdir(parents=True, exist_ok=True)
        for f, tile in zip(frames, tiles, strict=True):
            write_png(out / f"frame_{f:07.2f}.png".replace(".", "_", 1).replace("_png", ".png"), tile)
        print(f"wrote {len(tiles)} frames to {out}")
    else:
        write_png(out, contact_sheet(tiles, columns=args.columns))
        print(f"wrote {out} ({len(tiles)} frames{', original | optimized' if original is not None else ''})")
    return 0


def _torque_tint(scene: Scene) -> Callable[[float], np.ndarray]:
    problem = build_problem(scene)
    ev = Evaluator(problem).evaluate(problem.x0)
    relative = ev.relative_joint_torque()

    def at(frame: float) -> np.ndarray:
        return np.asarray(relative[int(np.argmin(np.abs(ev.times - frame)))])

    return at


def cmd_gui(args: argparse.Namespace) -> int:
    from optimo_rt.app import Script, run_editor
    from optimo_rt.plugins import load_plugin

    notes: list[str] = []

    def note(line: str) -> None:  # an import warning: on stderr, and in the editor's window
        _warn(line)
        notes.append(f"{Path(args.scene).name}: {line}")

    scene = load_scene(args.scene, args.animation, note)
    for plugin in args.plugin or []:
        load_plugin(plugin)
    if args.frames is not None and args.frames < 1:
        raise InputError("--frames", str(args.frames), "must be at least 1")
    path = native_path(args.scene)  # Save writes back only to a file in optimo-rt's own format
    script = Script(
        frames=args.frames,
        optimize=args.optimize,
        scrub_and_adopt=args.scrub_and_adopt,
        screenshot=Path(args.screenshot) if args.screenshot else None,
        report=Path(args.report) if args.report else None,
        steps=[step for step in (args.session or "").split(";") if step],
    )
    if script.steps and script.frames is None:
        raise InputError("--session", args.session, "needs --frames N (the most frames it may take)")
    if script.screenshot is not None and script.frames is None:
        raise InputError("--screenshot", args.screenshot, "needs --frames N (the frame to take it after)")
    plugins = tuple(str(Path(p).resolve()) for p in args.plugin or [])
    return run_editor(
        scene, path, script, _parse_size(args.size), args.solver_binding, args.worker, plugins, tuple(notes)
    )


EXPORT_FORMATS = ("native", "optimo", "anim", "gltf", "bvh")


def _format_of(path: str, asked: str | None) -> str:
    if asked:
        return asked
    low = path.lower()
    for ext, fmt in (
        (".anim", "anim"),
        (".bvh", "bvh"),
        (".glb", "gltf"),
        (".gltf", "gltf"),
        (".json", "native"),
    ):
        if low.endswith(ext):
            return fmt
    raise InputError(path, "", "cannot tell the format from the extension: use --format")


def cmd_convert(args: argparse.Namespace) -> int:
    from optimo_rt.io.bvh import save_bvh
    from optimo_rt.io.gltf_export import save_gltf
    from optimo_rt.io.maya_anim import import_anim, read_anim, save_anim

    fmt = _format_of(args.output, args.format)
    if str(args.input).lower().endswith(".anim"):
        if not args.onto:
            raise InputError(
                args.input, "", "a .anim file holds curves, not a rig: give the rig with --onto SCENE"
            )
        notes: list[str] = []
        scene = import_anim(read_anim(args.input), load_scene(args.onto, args.animation, _warn), notes)
        for n in notes:
            _warn(n)
    else:
        if args.onto:
            raise InputError("--onto", args.onto, "only a .anim input is imported onto another scene's rig")
        scene = load_scene(args.input, args.animation, _warn)
    if fmt in ("native", "optimo"):
        save_scene(scene, args.output, fmt)
    elif fmt == "anim":
        save_anim(scene, args.output)
    elif fmt == "gltf":
        save_gltf(scene, args.output)
    else:
        save_bvh(scene, args.output)
    print(f"wrote {args.output} ({fmt})")
    return 0


def cmd_info(args: argparse.Namespace) -> int:
    if str(args.scene).lower().endswith(".anim"):
        from optimo_rt.io.maya_anim import describe, read_anim

        print(describe(read_anim(args.scene)))
        return 0
    scene = _load(args)
    problem = build_problem(scene)
    rig = scene.rig
    print(f"scene {scene.name}: frames {scene.min_frame:g}..{scene.max_frame:g} at {scene.fps:g} fps")
    print(f"{len(rig.joints)} joints, {len(rig.ik_handles)} IK handles, ", end="")
    print(f"{scene.key_count()} keys, {problem.n} parameters")
    ik = rig.ik_joints()
    for i, j in enumerate(rig.joints):
        depth = 0
        p = j.parent
        while p >= 0:
            depth += 1
            p = rig.joints[p].parent
        tag = " (IK)" if i in ik else ""
        chans = []
        for axis, c in zip(ROTATION_CHANNELS, j.channels, strict=True):
            if c.animated:
                chans.append(f"{axis}: {len(c.keys)} keys")
            elif c.value != 0.0:
                chans.append(f"{axis} = {c.value:g}")
        print(f"{'  ' * depth}{j.name}{tag}" + (f"   {', '.join(chans)}" if chans else ""))
    for h in rig.ik_handles:
        chans = [
            f"{a}: {len(c.keys)} keys"
            for a, c in zip(POSITION_CHANNELS, h.channels, strict=True)
            if c.animated
        ]
        print(f"IK {h.name}: {h.root} -> {h.end_effector}   {', '.join(chans)}")
    if args.cost:
        ev = Evaluator(problem).evaluate(problem.x0)
        print(f"torque integral {ev.torque_integral:.6g} N^2 m^2 s over {len(ev.times)} samples")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="optimo-rt", description="Optimization-guided editing of keyframed character motion."
    )
    sub = p.add_subparsers(dest="command")
    o = sub.add_parser("optimize", help="optimize the tangent handles of a scene (keys never move)")
    o.add_argument("scene", nargs="?", default=f"builtin:{DEFAULT}", help="a scene file or builtin:NAME")
    o.add_argument("-o", "--output", help="write the optimized scene here")
    o.add_argument("--format", choices=FORMATS, default="native", help="format of the output scene")
    o.add_argument("--reg", type=float, help="global regularization weight (0 = naive optimization)")
    o.add_argument(
        "--joint-reg", action="append", metavar="NAME=W", help="per-joint regularization (repeatable)"
    )
    o.add_argument(
        "--kernel", action="append", metavar="CENTER:SIGMA", help="Gaussian cost-weight kernel, frames"
    )
    o.add_argument("--max-evals", type=int, help="evaluation budget")
    o.add_argument("--algorithm", choices=sorted(ALGORITHMS), default="bobyqa")
    o.add_argument(
        "--term", action="append", metavar="SPEC",
        help="add a cost term: range:JOINT.rot_z:LO:HI[:W], jerk[:W], pose:FRAME[:W], plugin:NAME[:W] "
        "(radians, frames); W=0 removes it",
    )  # fmt: skip
    o.add_argument("--torque-weight", type=float, help="weight of the torque cost (1; 0 removes it)")
    o.add_argument(
        "--plugin", action="append", metavar="FILE.py", help="load a plugin module of Python cost terms"
    )
    o.add_argument("--summary-json", help="write a summary of the run as JSON")
    o.add_argument("-q", "--quiet", action="store_true", help="no progress or summary on the terminal")
    o.set_defaults(func=cmd_optimize)
    o.add_argument("--animation", help="which animation of a glTF file becomes the keys")
    r = sub.add_parser("render", help="render a contact sheet (or PNG sequence) offscreen")
    r.add_argument("scene", nargs="?", default=f"builtin:{DEFAULT}", help="a scene file or builtin:NAME")
    r.add_argument(
        "-o", "--output", required=True, help="OUT.png for a contact sheet, DIR/ for a PNG sequence"
    )
    r.add_argument("--frames", metavar="A:B:STEP", help="frames to draw (default: 8 across the scene)")
    r.add_argument("--size", default="640x360", metavar="WxH", help="size of each frame in pixels")
    r.add_argument("--columns", type=int, help="frames per row of the contact sheet")
    r.add_argument(
        "--compare", action="store_true", help="original and optimized side by side (optimizes first)"
    )
    r.add_argument("--torque", action="store_true", help="tint the character by joint torque")
    r.add_argument("--animation", help="which animation of a glTF file becomes the keys")
    r.add_argument("--reg", type=float, help="with --compare: global regularization weight")
    r.add_argument("--joint-reg", action="append", metavar="NAME=W", help="with --compare: per-joint weight")
    r.add_argument("--kernel", action="append", metavar="CENTER:SIGMA", help="with --compare: cost kernel")
    r.add_argument("--max-evals", type=int, help="with --compare: evaluation budget")
    r.set_defaults(func=cmd_render)
    c = sub.add_parser("convert", help="convert between native, OptiMo, Maya .anim, glTF and BVH")
    c.add_argument("input", help="a scene, builtin:NAME, a glTF file, or a .anim (with --onto)")
    c.add_argument("output", help="OUT.json | OUT.anim | OUT.glb | OUT.gltf | OUT.bvh")
    c.add_argument("--format", choices=EXPORT_FORMATS, help="output format (default: from the extension)")
    c.add_argument("--onto", help="with a .anim input: the scene whose rig receives its curves")
    c.add_argument("--animation", help="which animation of a glTF file becomes the keys")
    c.set_defaults(func=cmd_convert)
    g = sub.add_parser("gui", help="open the editor (the default command)")
    g.add_argument("scene", nargs="?", default=f"builtin:{DEFAULT}", help="a scene file or builtin:NAME")
    g.add_argument("--animation", help="which animation of a glTF file becomes the keys")
    g.add_argument("--size", default="1280x720", metavar="WxH", help="window size")
    g.add_argument("--frames", type=int, help="run this many frames, then exit (scripts and tests)")
    g.add_argument("--screenshot", help="with --frames: save the last frame as PNG")
    g.add_argument("--optimize", action="store_true", help="start an optimization at once")
    g.add_argument(
        "--scrub-and-adopt", action="store_true", help="with --frames: scrub back and adopt at the end"
    )
    g.add_argument("--report", help="with --frames: write what happened as JSON (tests)")
    g.add_argument(
        "--session", metavar="STEPS", help="with --frames: a scripted session, steps separated by ';' "
        "(open:PATH optimize evaluations:N stop finished scrub:FRACTION adopt save-as:PATH save reopen "
        "frames:N)"
    )  # fmt: skip
    g.add_argument("--solver-binding", choices=("ctypes", "module"), default="ctypes", help=argparse.SUPPRESS)
    g.add_argument(
        "--worker", choices=("process", "thread"), default="process", help="where the solver runs (process)"
    )
    g.add_argument(
        "--plugin", action="append", metavar="FILE.py", help="load a plugin module of Python cost terms"
    )
    g.set_defaults(func=cmd_gui)
    i = sub.add_parser("info", help="list joints, channels, keys and the parameter count")
    i.add_argument("scene", help="a scene file or builtin:NAME")
    i.add_argument("--cost", action="store_true", help="also evaluate the original motion's torque cost")
    i.add_argument("--animation", help="which animation of a glTF file becomes the keys")
    i.set_defaults(func=cmd_info)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    words = list(sys.argv[1:] if argv is None else argv)
    if not words or (words[0] not in COMMANDS and words[0] not in ("-h", "--help")):
        words = ["gui", *words]  # the editor is the default command: `optimo-rt [SCENE] [options]`
    args = parser.parse_args(words)
    try:
        return int(args.func(args))
    except InputError as e:
        sys.stderr.write(f"optimo-rt: error: {e.line()}\n")
        return EXIT_INPUT
    except SolverError as e:
        first = str(e).splitlines()[0] if str(e) else "the optimization failed"
        sys.stderr.write(f"optimo-rt: error: the optimization failed, no output written: {first}\n")
        return 1
    except OSError as e:
        name = getattr(e, "filename", None) or ""
        sys.stderr.write(f"optimo-rt: error: {name}: {e.strerror or e}\n")
        return EXIT_INPUT


if __name__ == "__main__":
    raise SystemExit(main())
