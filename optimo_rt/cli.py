"""Command line: ``optimo-rt optimize | info`` (more subcommands join as they land).

Bad input ends with one line on stderr naming the file (or option) and the place, exit code 2, no
traceback, and no output file: outputs are written atomically and only after success.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import threading
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn, TextIO, cast

import numpy as np

from optimo_rt import stopping
from optimo_rt.errors import ExportError, InputError, SolverError
from optimo_rt.io.bvh import UP_AXES, UpAxis
from optimo_rt.io.outputs import Output, check_outputs, write_outputs
from optimo_rt.io.scenes import FORMATS, dumps_scene, load_scene, native_path, save_scene
from optimo_rt.model import limits
from optimo_rt.model.builtin import DEFAULT
from optimo_rt.model.contacts import (
    DEFAULT_FRICTION,
    MAX_FRICTION,
    Contacts,
    default_contact_points,
    detect_schedule,
)
from optimo_rt.model.joint_limits import SOURCE_KEYED
from optimo_rt.model.plausibility import judge
from optimo_rt.model.rig import POSITION_CHANNELS, ROTATION_CHANNELS, free_body
from optimo_rt.model.rules import count_problem, kernel_problem, weight_problem
from optimo_rt.model.sampling import scene_quadrature
from optimo_rt.model.scene import ROOT_MODES, Kernel, Scene, Weights, check_scene
from optimo_rt.solver.cost import Evaluator
from optimo_rt.solver.flight import feasibility_lines
from optimo_rt.solver.free_cost import free_root_refusal, run_problem
from optimo_rt.solver.physics_report import figure_lines, physics_figures
from optimo_rt.solver.problem import Problem, build_problem, held_keys, nothing_free, scene_limits
from optimo_rt.solver.root_wrench import RootWrenchModel
from optimo_rt.solver.session import (
    ALGORITHM_NAMES,
    AUTO,
    CHECK_REFINE,
    CHECK_WARNING,
    SolverOptions,
    ThreadSession,
    check_problem_size,
    default_algorithm,
)
from optimo_rt.solver.start_check import check_start
from optimo_rt.solver.vocabulary import DEFAULT_WORKER, WORKERS

if TYPE_CHECKING:
    from optimo_rt.app import EditorWindow
    from optimo_rt.model.key_reduction import ReductionReport

EXIT_INPUT = 2
COMMANDS = ("optimize", "render", "convert", "gui", "info", "batch")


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
    problem = weight_problem(value)
    if problem:
        raise InputError(option, item, problem)
    return value


def _parse_kernel(item: str, option: str = "--kernel") -> Kernel:
    center, sep, sigma = item.partition(":")
    try:
        c, s = float(center), float(sigma)
    except ValueError:
        c = s = float("nan")
    if not sep or not np.isfinite(c) or not np.isfinite(s) or s <= 0:
        raise InputError(option, item, "expected CENTER:SIGMA in frames with SIGMA > 0, for example 20:3")
    problem = kernel_problem(c, s)
    if problem:
        raise InputError(option, item, problem)
    return Kernel(c, s)


def _max_evals(args: argparse.Namespace, scene: Scene) -> int:
    """--max-evals, checked (1 .. limits.MAX_EVALUATIONS), or the scene's own budget."""
    if args.max_evals is None:
        return scene.settings.max_evaluations
    problem = count_problem(args.max_evals, limits.MAX_EVALUATIONS)
    if problem:
        raise InputError("--max-evals", str(args.max_evals), problem)
    return int(args.max_evals)


class StoppedBeforeStart(Exception):
    """A stop signal came while the session was being set up (its models, the start's cost): there is
    no iterate yet, the motion as it was is the best so far."""


def _start_session(
    problem: Problem, weights: Weights, options: SolverOptions, source: str, patience: float | None = None
) -> ThreadSession:
    """A session for the problem; a start whose cost is not finite is an error naming ``source``.
    ``patience`` (a process that ends at once after a stop signal): the set-up runs on a worker, and a
    stop signal during it raises :class:`StoppedBeforeStart` at once, the worker left to the process's end."""
    check_problem_size(problem, options)

    def build() -> ThreadSession:
        with _from_file(source, problem.scene.name):
            try:
                return ThreadSession(problem, weights, options, signalled=stopping.requested)
            except RuntimeError as e:  # a plugin term that raises on the start's cost: one line
                raise SolverError(str(e)) from None

    if patience is None:
        return build()
    built: list[ThreadSession] = []
    failed: list[BaseException] = []

    def set_up() -> None:
        try:
            built.append(build())
        except BaseException as e:  # raised again on the calling thread
            failed.append(e)

    worker = threading.Thread(target=set_up, name="optimo-session-setup", daemon=True)
    worker.start()
    signalled_at: float | None = None
    while worker.is_alive():
        worker.join(0.02)
        if signalled_at is None and stopping.requested():
            signalled_at = time.perf_counter()  # a short set-up still ends with the start's cost
        waited = time.perf_counter() - signalled_at if signalled_at is not None else 0.0
        if worker.is_alive() and waited > SETUP_PATIENCE:
            raise StoppedBeforeStart()
    if failed:
        raise failed[0]
    return built[0]


@contextlib.contextmanager
def _from_file(source: str, scene_name: str) -> Iterator[None]:
    """Errors found while building the physics of a scene (the rig, the start's cost) name its file."""
    try:
        yield
    except InputError as e:
        if e.source.startswith("-") or e.source == source:
            raise
        place = e.place if e.source == scene_name else ": ".join(p for p in (e.source, e.place) if p)
        raise InputError(source, place, e.message) from None


def _weights_from_args(args: argparse.Namespace, scene: Scene) -> Weights:
    w = scene.settings.weights
    reg = w.regularization
    if args.reg is not None:
        reg = _non_negative("--reg", str(args.reg), str(args.reg))
    joint_reg = dict(w.joint_regularization)
    joint_reg.update(_parse_joint_reg(args.joint_reg or [], scene))
    kernels = tuple(_parse_kernel(k) for k in args.kernel) if args.kernel else w.kernels
    return Weights(reg, joint_reg, kernels)


LIMIT_CHOICES = ("on", "joints", "off")  # --limits: joint limits and keyed extent, joint limits only, none
SETUP_PATIENCE = 0.4  # seconds a stop signal during a run's set-up waits for it (then: the motion as it was)
SIGNAL_PATIENCE = 0.1  # seconds a stop signal waits for the run's next checkpoint (then: its best so far)
SHOWN_FINDINGS = 8  # the plausibility findings the CLI warns of one by one


def _with_choices(args: argparse.Namespace, scene: Scene) -> Scene:
    """The scene with --joints (the joints and IK handles the optimizer may change) and --limits applied."""
    settings = scene.settings
    joints = getattr(args, "joints", None)
    if joints is not None:
        names = tuple(n.strip() for n in joints.split(",") if n.strip())
        owners = [j.name for j in scene.rig.joints] + [h.name for h in scene.rig.ik_handles]
        if not names:
            raise InputError("--joints", joints, "name at least one joint (NAME[,NAME...])")
        for name in names:
            if name not in owners:
                known = ", ".join(owners[:12]) + (", ..." if len(owners) > 12 else "")
                why = f"no joint or IK handle of that name in {scene.name} ({known})"
                raise InputError("--joints", name, why)
        settings = replace(settings, selected=names)
    limits_choice = getattr(args, "limits", None)
    if limits_choice is not None:
        settings = replace(
            settings, joint_limits=limits_choice != "off", keep_keyed_extent=limits_choice == "on"
        )
    return replace(scene, settings=settings)


def _with_physics(args: argparse.Namespace, scene: Scene) -> Scene:
    """The scene with --root, --contacts and --friction applied: a free root without contact points
    gets the foot bones' corners and a schedule detected from the motion (unless --contacts off)."""
    settings = scene.settings
    root = getattr(args, "root", None)
    if root is not None:
        settings = replace(settings, root=root)
    contacts = settings.contacts
    choice = getattr(args, "contacts", None)
    if choice == "off":
        contacts = Contacts(ground_height=contacts.ground_height, friction=contacts.friction)
    elif settings.root == "free" and (choice == "auto" or not contacts.points):
        probe = replace(scene, settings=settings)
        points = contacts.points or default_contact_points(probe)
        kept = contacts.points and contacts.schedule
        schedule = contacts.schedule if kept else detect_schedule(probe, points)
        contacts = Contacts(points, schedule, contacts.ground_height, contacts.friction)
    physics = settings.physics
    weight = getattr(args, "residual_weight", None)
    if weight is not None:
        physics = replace(physics, residual=_non_negative("--residual-weight", str(weight), str(weight)))
    kernels = getattr(args, "residual_kernel", None)
    if kernels:
        allowed = tuple(_parse_kernel(k, "--residual-kernel") for k in kernels)
        physics = replace(physics, residual_kernels=allowed)
    settings = replace(settings, physics=physics)
    friction = getattr(args, "friction", None)
    if friction is not None:
        if not (np.isfinite(friction) and 0.0 <= friction <= MAX_FRICTION):
            why = f"a friction coefficient is from 0 to {MAX_FRICTION:g}"
            raise InputError("--friction", str(friction), why)
        contacts = replace(contacts, friction=float(friction))
    return replace(scene, settings=replace(settings, contacts=contacts))


def _algorithm(asked: str, problem: Problem) -> tuple[str, str]:
    """The algorithm a run uses and why: ``auto`` is :func:`default_algorithm`'s choice."""
    if asked == AUTO:
        return default_algorithm(problem)
    return asked, "chosen with --algorithm"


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


def _say(stream: TextIO, text: str) -> None:
    """Write to the terminal; a terminal that is gone (SIGHUP, a closed pipe) loses no result."""
    with contextlib.suppress(OSError, ValueError):
        stream.write(text)
        stream.flush()


def _progress(
    session: ThreadSession,
    stream: TextIO,
    quiet: bool,
    stop: Callable[[], bool] = stopping.requested,
    patience: float | None = None,
) -> bool:
    """Report the run until it ends; whether it did. A stop signal (Ctrl+C, SIGTERM, SIGHUP; see
    :mod:`stopping`), also one that came during start-up or a second one at once, stops it; the best
    result is kept. (``stop``: the signals, or what else ends a run early, such as a batch clip's
    deadline.) ``patience``: the seconds a stop signal waits for the run to reach its next checkpoint;
    past them this returns False with the worker still inside native code (None: until the end)."""
    interactive = stream.isatty()
    last = 0.0
    stop_sent = False
    give_up = float("inf")
    while True:
        done = session.finished(0.1)
        if not stop_sent and stop():  # a run that saw the signal itself may have ended already
            session.stop()
            if stopping.requested():  # a stop signal: the process is ending, its result goes unchecked
                session.skip_check()
                if patience is not None:
                    give_up = time.perf_counter() + patience
            stop_sent = True
            _say(stream, "\nstopping: keeping the best result so far\n")
            done = session.finished(0.1 if patience is None else min(0.1, patience))
        st = session.status()
        now = time.perf_counter()
        if not done and now >= give_up:  # inside native code: the best so far is taken without it
            return False
        if not quiet and (done or interactive or now - last >= 1.0):
            line = f"evaluations {st.evaluations:6d}   best cost {st.best_total:.6g}   {st.elapsed:6.2f} s"
            _say(stream, ("\r" + line) if interactive else (line + "\n"))
            last = now
        if done:
            if interactive and not quiet:
                _say(stream, "\n")
            return True


def _warn(message: str) -> None:
    sys.stderr.write(f"optimo-rt: warning: {message}\n")


def up_axis(args: argparse.Namespace) -> UpAxis:
    """The --up of a command that reads a BVH file (auto where the command has no such option)."""
    return cast("UpAxis", getattr(args, "up", None) or "auto")


def _load(args: argparse.Namespace) -> Scene:
    return load_scene(args.scene, getattr(args, "animation", None), _warn, up_axis(args))


def _optimize_quietly(scene: Scene, weights: Weights, max_evals: int, source: str) -> Scene:
    problem = build_problem(scene)
    options = SolverOptions(algorithm=default_algorithm(problem)[0], max_evaluations=max_evals)
    session = _start_session(problem, weights, options, source)
    session.start()
    result = session.wait()
    return replace(problem.apply(result.x).with_weights(weights), original=scene.original or scene.rig)


def cmd_optimize(args: argparse.Namespace) -> int:
    asked = (("-o", args.output), ("--summary-json", args.summary_json))
    outputs = [Output(option, path) for option, path in asked if path is not None]
    check_outputs(outputs, [args.scene, *(args.plugin or [])])
    out_scene, summary = optimize_scene(args, _load(args), _warn, sys.stderr, patience=SIGNAL_PATIENCE)
    folder = Path(args.output).parent if args.output else None
    data = {
        "-o": dumps_scene(out_scene, args.format, folder),
        "--summary-json": json.dumps(summary, indent=2) + "\n",
    }
    write_outputs([(o, data[o.option].encode("utf-8")) for o in reversed(outputs)])  # the summary first
    if not args.quiet:
        print(f"{summary['parameters']} parameters, {summary['evaluations']} evaluations", end="")
        print(f" in {summary['seconds']:.2f} s ({summary['stopped_reason']})")
        checked = ""
        if summary["cost_after_check"] is not None:
            checked = f" (checked at {CHECK_REFINE}x the nodes: {summary['cost_after_check']:.6g})"
        terms_before, terms_after = summary["terms_before"] or {}, summary["terms_after"] or {}
        if summary["cost_before"] is not None:
            print(f"cost {summary['cost_before']:.6g} -> {summary['cost_after']:.6g}{checked}")
        width = max((len(n) for n in terms_before), default=0)
        for name, b in terms_before.items():
            print(f"  {name:{width}s} {b:.6g} -> {terms_after[name]:.6g}")
        if "physics_before" in summary:
            b, a = summary["physics_before"], summary["physics_after"]
            for name in ("residual_force", "residual_moment", "torque_rms", "sliding_mm_per_stance"):
                if name in b:
                    print(f"  {name} {b[name]:.4g} -> {a[name]:.4g}")
        if args.output:
            print(f"wrote {args.output} ({args.format})")
    if summary["check_skipped"] and stopping.requested():
        stopping.end_at_once()  # the entry point ends the process once main returns: no worker is waited for
    return 0


def optimize_scene(
    args: argparse.Namespace,
    scene: Scene,
    warn: Callable[[str], None],
    progress_to: TextIO,
    stop: Callable[[], bool] = stopping.requested,
    patience: float | None = None,
) -> tuple[Scene, dict[str, Any]]:
    """The optimize command's pipeline on a loaded scene: its options (``args``: --reg, --term, --max-evals,
    --algorithm ...), the run (progress to ``progress_to`` unless --quiet; ``stop()`` true ends it with
    the best so far), the result check; the optimized scene and the summary that --summary-json writes.
    ``patience``: on a stop signal, the seconds to wait for the run's next checkpoint before its best
    so far is taken from a worker still inside native code, which is left running (only for a process
    that ends at once after this; None: the run's end is waited for). A stop signal skips the result
    check and the plausibility report. ``optimo-rt batch`` runs every clip through this too."""
    scene = _with_physics(args, _with_choices(args, _with_terms(args, scene)))
    weights = _weights_from_args(args, scene)
    max_evals = _max_evals(args, scene)
    if getattr(args, "root", None) == "free":  # asked for: the free root's physics or nothing
        problem, held = build_problem(scene), ""
        why = free_root_refusal(problem)
    else:  # the scene's own setting: a clip too long for it runs with the root held, and says so
        problem, held = run_problem(scene)
        why = ""
    why = nothing_free(problem) or why
    if why:
        raise InputError(args.scene, "", why)
    if held:
        warn(held)
    algorithm, algorithm_reason = _algorithm(getattr(args, "algorithm", AUTO), problem)
    options = SolverOptions(algorithm=algorithm, max_evaluations=max_evals)
    for line in problem.warnings:
        warn(line)
    common: dict[str, Any] = {
        "scene": str(args.scene),
        "parameters": problem.n,
        "keys": scene.key_count(),
        "samples": len(scene_quadrature(scene).times),  # the cost integral's quadrature nodes
        "algorithm": algorithm,
        "algorithm_reason": algorithm_reason,
        "root": problem.scene.settings.root,  # the run's: "fixed" where a free root was held for it
        "root_held": held or None,
        "joints": list(scene.settings.selected),
        "limits": {
            "joint_limits": scene.settings.joint_limits,
            "keep_keyed_extent": scene.settings.keep_keyed_extent,
        },
        "weights": {
            "regularization": weights.regularization,
            "joint_regularization": dict(weights.joint_regularization),
            "kernels": [[k.center, k.sigma] for k in weights.kernels],
        },
        "output": str(args.output) if args.output else None,
    }
    t0 = time.perf_counter()
    try:
        session = _start_session(problem, weights, options, str(args.scene), patience)
    except StoppedBeforeStart:  # the motion as it was is the best so far: written unchanged
        warn("a stop signal came before the run's first evaluation: the motion is written as it was")
        return replace(scene.with_weights(weights), original=scene.original or scene.rig), {
            **common, "evaluations": 0, "seconds": time.perf_counter() - t0, "cost_before": None,
            "cost_after": None, "terms_before": None, "terms_after": None,
            "stopped_reason": "stopped before the first evaluation", "improved": False,
            "cost_after_check": None, "check_relative_error": None, "check_skipped": True,
            "plausibility": None, "plausibility_skipped": "a stop signal ended the run",
        }  # fmt: skip
    session.start()
    ended = _progress(session, progress_to, args.quiet, stop, patience)
    result = session.wait() if ended else session.abandon()
    before = session.original()
    # onto the scene: a run that held a free root leaves the setting as it was
    out_scene = replace(
        problem.apply(result.x, scene).with_weights(weights), original=scene.original or scene.rig
    )
    summary: dict[str, Any] = {
        **common,
        "evaluations": result.evaluations,
        "seconds": result.seconds,
        "cost_before": before.total,
        "cost_after": result.total,
        "terms_before": _terms(session.term_names, before.terms),
        "terms_after": _terms(session.term_names, result.terms),
        "stopped_reason": result.stopped_reason,
        "improved": result.improved,
        "cost_after_check": result.checked_cost,
        "check_relative_error": result.check_relative_error,
        "check_skipped": result.check_skipped,  # a stop signal ended the run: no result check
    }
    error = result.check_relative_error
    if error is not None and error > CHECK_WARNING:
        warn(
            f"the result's cost differs by {100 * error:.1f} % from its check at {CHECK_REFINE}x the "
            "quadrature's nodes: the reported cost is not converged"
        )
    if not result.improved:
        warn("the optimization did not improve on the original motion")
    if result.check_skipped:  # a stop signal: the process is ending (the report takes seconds on a clip)
        summary["plausibility"] = None  # and no free root's physics figures (two checked evaluations)
        summary["plausibility_skipped"] = "a stop signal ended the run"
        output = args.output or "the output"
        warn(
            "a stop signal ended the run: its result is neither checked nor judged for plausibility "
            f"(`optimo-rt info --cost {output}` evaluates its cost; a run that ends on its own does both)"
        )
        return out_scene, summary
    if problem.scene.settings.root == "free":  # on the checked integral: CHECK_REFINE times the nodes
        checked = Evaluator(problem, weights, refine=CHECK_REFINE)
        summary["physics_before"] = physics_figures(checked, checked.evaluate(problem.x0))
        summary["physics_after"] = physics_figures(checked, checked.evaluate(result.x))
    report = judge(out_scene, scene)
    summary["plausibility"] = report.as_json()
    for finding in report.findings[:SHOWN_FINDINGS]:
        warn(f"implausible: {finding.text}")
    if len(report.findings) > SHOWN_FINDINGS:
        more = len(report.findings) - SHOWN_FINDINGS
        warn(f"implausible: {more} more findings (--summary-json lists them)")
    return out_scene, summary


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
    if not all(scene.min_frame <= v <= scene.max_frame for v in values[:2]):
        raise InputError(
            "--frames", text, f"frames must lie in the scene's range {scene.min_frame:g}..{scene.max_frame:g}"
        )
    if len(values) == 1:
        return np.array(values)
    a, b = values[0], values[1]
    step = values[2] if len(values) == 3 else (b - a) / 7.0
    if step <= 0 or b < a:
        raise InputError("--frames", text, "needs A <= B and a positive STEP")
    count = (b - a) / step + 1  # before any array is made: 1:1e308:1e-300 would not fit in memory
    if not count <= MAX_PICTURE_FRAMES:
        raise InputError("--frames", text, f"{count:.3g} frames: at most {MAX_PICTURE_FRAMES} in one picture")
    frames = np.arange(a, b + 1e-9 * max(1.0, abs(b)), step)
    return frames[:MAX_PICTURE_FRAMES]


MAX_PICTURE_FRAMES = 400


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

    folder = args.output != "" and (args.output.endswith(("/", os.sep)) or Path(args.output).is_dir())
    check_outputs([Output("-o", args.output, folder=folder)], [args.scene])
    scene = _load(args)
    frames = _parse_frames(args.frames, scene)
    size = _parse_size(args.size)
    if args.columns is not None and not 1 <= args.columns <= MAX_PICTURE_FRAMES:
        raise InputError(
            "--columns", str(args.columns), f"must be a whole number from 1 to {MAX_PICTURE_FRAMES}"
        )
    pixels = len(frames) * size[0] * size[1] * (2 if args.compare else 1)
    if pixels > limits.MAX_PIXELS:
        raise InputError(
            "--size",
            args.size,
            f"{len(frames)} frame(s) of {size[0]}x{size[1]} are {pixels:.3g} pixels, past the "
            f"{limits.MAX_PIXELS:.3g} a render holds: fewer frames (--frames) or a smaller size",
        )
    weights = _weights_from_args(args, scene)
    max_evals = _max_evals(args, scene)
    original = None
    if args.compare:
        original = original_scene(scene)
        if original is None:
            original = scene
            scene = _optimize_quietly(scene, weights, max_evals, str(args.scene))
    character, warnings = load_character(scene)
    for w in warnings:
        _warn(w)
    torque = _torque_tint(scene, str(args.scene)) if args.torque else None
    ctx = standalone_context()
    images = render_frames(ctx, scene, character, frames, size, original, torque=torque)
    tiles = [img if before is None else side_by_side(before, img) for img, before in images]
    out = Path(args.output)
    if folder:
        out.mkdir(parents=True, exist_ok=True)
        for f, tile in zip(frames, tiles, strict=True):
            write_png(out / f"frame_{f:07.2f}.png".replace(".", "_", 1).replace("_png", ".png"), tile)
        print(f"wrote {len(tiles)} frames to {out}")
    else:
        write_png(out, contact_sheet(tiles, columns=args.columns))
        print(f"wrote {out} ({len(tiles)} frames{', original | optimized' if original is not None else ''})")
    return 0


def _torque_tint(scene: Scene, source: str) -> Callable[[float], np.ndarray]:
    problem = build_problem(scene)
    with _from_file(source, scene.name):
        evaluator = Evaluator(problem)
    check_start(evaluator, problem.x0, source)
    ev = evaluator.evaluate(problem.x0).display()
    relative = ev.relative_joint_torque()

    def at(frame: float) -> np.ndarray:
        return np.asarray(relative[int(np.argmin(np.abs(ev.times - frame)))])

    return at


def cmd_gui(args: argparse.Namespace) -> int:
    return editor_window(args).run()


def editor_window(args: argparse.Namespace) -> EditorWindow:
    """The editor of the ``gui`` command's arguments, ready to run (its scene read, its options checked)."""
    from optimo_rt.app import EDITOR_WORKER_NICE, FrameLimit, open_editor
    from optimo_rt.plugins import load_plugin
    from optimo_rt.ui.files import import_note

    notes: list[str] = []

    def note(line: str) -> None:  # an import warning: on stderr, and in the editor's window
        _warn(line)
        notes.append(import_note(args.scene, line))

    scene = load_scene(args.scene, args.animation, note, up_axis(args))
    from optimo_rt.model.key_reduction import reduction_hint

    hint = reduction_hint(scene)
    if hint:
        notes.append(import_note(args.scene, hint))
    for plugin in args.plugin or []:
        load_plugin(plugin)
    if args.frames is not None and args.frames < 1:
        raise InputError("--frames", str(args.frames), "must be at least 1")
    path = native_path(args.scene)  # Save writes back only to a file in optimo-rt's own format
    limit = FrameLimit(args.frames, Path(args.screenshot) if args.screenshot else None)
    if limit.screenshot is not None and limit.frames is None:
        raise InputError("--screenshot", args.screenshot, "needs --frames N (the frame to take it after)")
    if args.screenshot is not None:
        check_outputs([Output("--screenshot", args.screenshot)], [args.scene, *(args.plugin or [])])
    plugins = tuple(str(Path(p).resolve()) for p in args.plugin or [])
    source = Path(args.scene).resolve() if Path(args.scene).is_file() else None  # Save as starts beside it
    size = _parse_size(args.size) if args.size else None  # none asked for: as the window was last closed
    return open_editor(
        scene, path, limit, size, args.solver_binding, args.worker, plugins, tuple(notes),
        source, EDITOR_WORKER_NICE if args.worker_nice is None else args.worker_nice, args.animation,
    )  # fmt: skip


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


def _warn_renamed(scene: Scene, fmt: str, warn: Callable[[str], None]) -> None:
    """Names the export format cannot hold are written escaped (see io/names.py): say which."""
    from optimo_rt.io import names

    if fmt in names.FORMATS:
        owners = scene.owner_names() if fmt == "anim" else scene.rig.names
        for name, written in names.changed_names(owners, fmt):
            warn(f"{name!r} is written as {written!r}: a {fmt} name cannot hold that")


ALL_ANIMATIONS = "all"
AUTO_FPS = "auto"


def fps_option(text: str) -> float | str:
    """--fps: a number, or ``auto``."""
    if text == AUTO_FPS:
        return AUTO_FPS
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number or 'auto': {text!r}") from None


def _gltf_animations(args: argparse.Namespace, fmt: str) -> tuple[Scene, list[Scene]]:
    """The input scene and, with ``--animation all`` from a glTF into a glTF, the scenes of its other
    animations; a glTF input with several animations converted one only says so."""
    from optimo_rt.io.gltf import animation_names, is_gltf_path

    if args.animation != ALL_ANIMATIONS or not is_gltf_path(args.input):
        scene = load_scene(args.input, args.animation, _warn, up_axis(args))
        names = animation_names(args.input) if is_gltf_path(args.input) else []
        if len(names) > 1 and args.animation is None:
            _warn(
                f"{args.input} holds {len(names)} animations ({', '.join(names[:6])}): converting "
                f"{names[0]!r} only (--animation NAME picks another"
                + (", --animation all writes every one)" if fmt == "gltf" else ")")
            )
        return scene, []
    if fmt != "gltf":
        raise InputError(
            "--animation", ALL_ANIMATIONS, f"every animation goes into a glTF output only, not {fmt}"
        )
    names = animation_names(args.input)
    if not names:
        raise InputError(args.input, "animations", "the file has no animation")
    scenes = [load_scene(args.input, name, _warn if k == 0 else None) for k, name in enumerate(names)]
    return scenes[0], scenes[1:]


ANIM_NEEDS_RIG = "a .anim file holds curves, not a rig: give the rig with --onto SCENE"


def is_anim(path: str | os.PathLike[str]) -> bool:
    """A Maya ``.anim`` file: curves without a rig (imported onto another scene's rig)."""
    return str(path).lower().endswith(".anim")


def load_anim_onto(
    path: str, onto: str | None, animation: str | None, warn: Callable[[str], None], up: UpAxis = "auto"
) -> Scene:
    """A ``.anim`` file's curves on the rig of the scene ``onto`` (its ``animation``, for a glTF; its
    ``up``, for a BVH), checked as a scene; the import's notes go to ``warn``."""
    from optimo_rt.io.maya_anim import import_anim, read_anim

    if not onto:
        raise InputError(path, "", ANIM_NEEDS_RIG)
    notes: list[str] = []
    scene = import_anim(read_anim(path), load_scene(onto, animation, warn, up), notes)
    check_scene(scene, str(path))
    for n in notes:
        warn(n)
    return scene


def cmd_convert(args: argparse.Namespace) -> int:
    check_outputs([Output("OUTPUT", args.output)], [args.input, args.onto])
    fmt = _format_of(args.output, args.format)
    more: list[Scene] = []  # with --animation all: the glTF's other animations
    if is_anim(args.input):
        scene = load_anim_onto(args.input, args.onto, args.animation, _warn, up_axis(args))
    else:
        if args.onto:
            raise InputError("--onto", args.onto, "only a .anim input is imported onto another scene's rig")
        scene, more = _gltf_animations(args, fmt)
    _check_rate(scene, fmt, args.fps)  # before the reduction: a bad rate is the only line
    if args.reduce_keys is not None:
        scene, report = reduce_scene(scene, args.reduce_keys)
        print(
            f"reduced {report.keys_before} keys to {report.keys_after} ({100 * report.ratio:.1f} %) in "
            f"{report.seconds:.2f} s; worst error {report.worst_rotation_deg:.3g} deg"
        )
    export_scene(scene, args.output, fmt, args.fps, _warn, also=more)
    print(f"wrote {args.output} ({fmt})")
    return 0


def reduce_scene(scene: Scene, tolerance_deg: float) -> tuple[Scene, ReductionReport]:
    """--reduce-keys DEG: the scene refitted with few keys, every frame within DEG degrees."""
    from optimo_rt.model.key_reduction import reduce_keys_report

    if not (np.isfinite(tolerance_deg) and tolerance_deg > 0):
        raise InputError("--reduce-keys", str(tolerance_deg), "the tolerance must be degrees > 0")
    return reduce_keys_report(scene, tolerance_deg)


def _sampled(fmt: str) -> Callable[[Scene, float], np.ndarray]:
    """The sample frames of a sampled export: glTF keeps every key's time, BVH a uniform rate."""
    from optimo_rt.io.timing import exact_frames, uniform_frames

    return exact_frames if fmt == "gltf" else uniform_frames


def _check_rate(scene: Scene, fmt: str, fps: float | str | None) -> None:
    """--fps: only for sampled exports, and a rate the scene can take (``auto`` is chosen later)."""
    from optimo_rt.io.timing import export_rate

    if fps is not None and fmt not in ("gltf", "bvh"):
        raise InputError("--fps", str(fps), f"only sampled exports (glTF, BVH) take a rate, not {fmt}")
    if fps != AUTO_FPS:
        export_rate(scene, None if fps is None else float(fps))


def export_scene(
    scene: Scene,
    output: str | Path,
    fmt: str,
    fps: float | str | None,
    warn: Callable[[str], None],
    also: Sequence[Scene] = (),
    say: Callable[[str], None] = print,
) -> None:
    """Write the scene in one of EXPORT_FORMATS (glTF and BVH sampled at ``fps``: a rate, ``auto`` or
    None for the scene's own), atomically, after warning of what the format cannot hold; ``also``: more
    animations of the same rig (a glTF output only). ``convert`` and ``batch`` export with it."""
    from optimo_rt.io.bvh import save_bvh
    from optimo_rt.io.export_notes import export_losses
    from optimo_rt.io.gltf_export import save_gltf
    from optimo_rt.io.maya_anim import save_anim
    from optimo_rt.io.timing import auto_rate, export_rate, sampling_loss, sampling_warning

    _check_rate(scene, fmt, fps)
    if fps == AUTO_FPS:
        rate, between = auto_rate(scene, _sampled(fmt))
        say(f"sampling at {rate:g} a second: within {between:.3g} deg of the motion between samples")
    else:
        rate = export_rate(scene, None if fps is None else float(fps))
    for note in export_losses(scene, fmt):
        warn(note)
    if fmt in ("gltf", "bvh"):
        frames = _sampled(fmt)(scene, rate)
        for loss in (
            sampling_loss(scene, frames),
            None if fps == AUTO_FPS else sampling_warning(scene, frames, rate, fmt),
        ):
            if loss:
                warn(loss)
    _warn_renamed(scene, fmt, warn)
    if fmt in ("native", "optimo"):
        save_scene(scene, output, fmt)
    elif fmt == "anim":
        save_anim(scene, output)
    elif fmt == "gltf":
        save_gltf(scene, output, rate, also=also)
    else:
        save_bvh(scene, output, rate)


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
    held = held_keys(scene)
    print(
        f"{scene.key_count()} keys, {problem.n} parameters"
        + (f" ({held} keys held: broken tangents)" if held else "")
    )
    g = scene.settings.gravity
    print(f"gravity {g[0]:g} {g[1]:g} {g[2]:g} m/s^2" + (" (none, as in OptiMo)" if not any(g) else ""))
    print(root_line(scene))
    for line in contact_lines(scene):
        print(line)
    for line in problem.warnings:
        _warn(line)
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
        for axis, c in zip(POSITION_CHANNELS, j.translation or (), strict=False):
            if c.animated:
                chans.append(f"{axis}: {len(c.keys)} keys")
        print(f"{'  ' * depth}{j.name}{tag}" + (f"   {', '.join(chans)}" if chans else ""))
    for h in rig.ik_handles:
        chans = [
            f"{a}: {len(c.keys)} keys"
            for a, c in zip(POSITION_CHANNELS, h.channels, strict=True)
            if c.animated
        ]
        print(f"IK {h.name}: {h.root} -> {h.end_effector}   {', '.join(chans)}")
    _print_limits(scene, problem)
    if args.cost:
        if scene.settings.root == "free" and not scene.settings.contacts.points:
            scene = _with_physics(args, scene)  # as optimize does
            problem = build_problem(scene)
            found = scene.settings.contacts
            stances = sum(len(run) for run in found.intervals)
            print(f"contacts: {len(found.points)} points on the feet, {stances} stances detected")
        with _from_file(str(args.scene), scene.name):
            evaluator = Evaluator(problem)
        check_start(evaluator, problem.x0, str(args.scene))
        ev = evaluator.evaluate(problem.x0)
        print(f"torque integral {ev.torque_integral:.6g} N^2 m^2 s ({len(ev.times)} quadrature nodes)")
        if scene.settings.root == "free":
            _print_root_wrench(scene, evaluator, problem)
    return 0


def _print_root_wrench(scene: Scene, evaluator: Evaluator, problem: Problem) -> None:
    """``info --cost`` on a free root: the residual root wrench and what cannot become physical."""
    motion = evaluator.motion(problem.x0)
    model = RootWrenchModel(scene)
    w = model.evaluate(evaluator.times, motion.angles, motion.velocities, motion.accelerations)
    force = np.linalg.norm(w.force, axis=1) / w.weight
    torque = np.linalg.norm(w.torque, axis=1)
    print(
        f"root wrench on {scene.rig.joints[model.body].name} ({w.mass:.3g} kg, before contacts): "
        f"force {force.mean():.3g} of the weight on average ({force.min():.3g} to {force.max():.3g}), "
        f"torque {torque.mean():.3g} N m on average (peak {torque.max():.3g})"
    )
    for line in feasibility_lines(scene, w):
        print(f"flight: {line}")
    for line in figure_lines(physics_figures(evaluator, evaluator.evaluate(problem.x0))):
        print(line)


def root_line(scene: Scene) -> str:
    """``info``'s line on the root: which body a free root frees, or where a fixed one is held."""
    rig = scene.rig
    if scene.settings.root == "free":
        name = rig.joints[free_body(rig)].name
        return f"root free: {name} goes where its curves take it, nothing holds it"
    name = next(j.name for j in rig.joints if j.parent < 0)
    return f"root fixed: {name} is held at its offset (as in OptiMo)"


def contact_lines(scene: Scene) -> list[str]:
    """``info``'s lines on the contacts: the ground, the friction, each point's joint and schedule."""
    c = scene.settings.contacts
    if not c.points:
        return []
    out = [
        f"contacts: {len(c.points)} points, ground at height {c.ground_height:g} units, "
        f"friction {c.friction:g}"
    ]
    for p, intervals in zip(c.points, c.intervals, strict=True):
        spans = ", ".join(f"{iv.start:g}-{iv.end:g}" for iv in intervals) or "never"
        out.append(f"  {p.name} (on {p.joint}): touches the ground in frames {spans}")
    return out


def _print_limits(scene: Scene, problem: Problem) -> None:
    """``info``: the limit of every animated rotation channel, and where it comes from."""
    settings = scene.settings
    held = [
        what
        for what, on in (
            ("joint limits", settings.joint_limits),
            ("keyed extents", settings.keep_keyed_extent),
        )
        if on
    ]
    print("limits: the optimizer keeps " + (" and ".join(held) if held else "none (switched off)"))
    resolved = problem.limits if problem.limits is not None else scene_limits(scene)
    for c in resolved.channels:
        joint = scene.rig.joints[scene.rig.index(c.joint)]
        if not joint.channels[c.axis].animated:
            continue
        line = f"  {c.label}  {c.describe()}"
        if c.source != SOURCE_KEYED:
            line += (
                f"; keyed extent + margin {np.degrees(c.keyed_lo):.1f} .. {np.degrees(c.keyed_hi):.1f} deg"
            )
        else:
            line += ": no joint limit known for this joint's name or in the file"
        print(line)


class _Parser(argparse.ArgumentParser):
    """Usage errors in one line: ``optimo-rt: error: ...`` (exit 2)."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_INPUT, f"optimo-rt: error: {message} (see '{self.prog} --help')\n")


def _dash_values(parser: argparse.ArgumentParser, words: list[str]) -> list[str]:
    """``--size -640x360`` read as ``--size=-640x360``: a word after an option that takes one value is that
    value even when it starts with '-' (a negative number), unless it is one of the command's options.
    (argparse alone reads ``-1e308`` or ``-640x360`` as an unknown option: "expected one argument".)"""
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    sub = commands.choices.get(words[0]) if words else None
    if sub is None:
        return words
    known = sub._option_string_actions
    out = words[:1]
    i = 1
    while i < len(words):
        word = words[i]
        if word == "--":
            out.extend(words[i:])
            break
        action = known.get(word)
        nxt = words[i + 1] if i + 1 < len(words) else ""
        dashed = len(nxt) > 1 and nxt[0] == "-" and nxt not in known and nxt != "--"
        if action is not None and action.nargs is None and dashed:
            out.append(f"{word}={nxt}" if word.startswith("--") else word + nxt)
            i += 2
            continue
        out.append(word)
        i += 1
    return out


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="optimo-rt", description="Optimization-guided editing of keyframed character motion.")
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
    o.add_argument(
        "--max-evals", type=int,
        help=f"evaluations the optimizer may make, 1 to {limits.MAX_EVALUATIONS} (plus the start's own)",
    )  # fmt: skip
    o.add_argument(
        "--algorithm",
        choices=(AUTO, *ALGORITHM_NAMES),
        default=AUTO,
        help="auto (default): Levenberg-Marquardt where the cost is a sum of squares, else BOBYQA "
        "(the paper's), else L-BFGS; the summary says which ran and why",
    )
    o.add_argument(
        "--joints",
        metavar="NAME[,NAME...]",
        help="optimize only these joints and IK handles (default: the scene's choice, else all)",
    )
    o.add_argument(
        "--limits",
        choices=LIMIT_CHOICES,
        help="on (default): keep joint limits and each channel's keyed extent; joints: joint limits only; "
        "off: neither (with --reg 0, the paper's naive optimization)",
    )
    o.add_argument(
        "--term", action="append", metavar="SPEC",
        help="add a cost term: range:JOINT.rot_z:LO:HI[:W], jerk[:W], pose:FRAME[:W], plugin:NAME[:W] "
        "(radians, frames); W=0 removes it",
    )  # fmt: skip
    o.add_argument("--torque-weight", type=float, help="weight of the torque cost (1; 0 removes it)")
    o.add_argument(
        "--root", choices=ROOT_MODES,
        help="fixed: the character hangs from its root (as in OptiMo); free: nothing holds it, the residual "
        "root wrench and the contacts enter the cost (default: the scene's)",
    )  # fmt: skip
    o.add_argument(
        "--contacts", choices=("auto", "off"),
        help="auto: the foot bones' corners with a schedule detected from the motion where the scene has "
        "none; off: no contacts (default: the scene's, else auto with a free root)",
    )  # fmt: skip
    o.add_argument(
        "--residual-weight", type=float,
        help="a free root: weight of the residual root wrench (1 = as much as the original motion's)",
    )  # fmt: skip
    o.add_argument(
        "--residual-kernel", action="append", metavar="CENTER:SIGMA",
        help="a free root: lower the residual's weight around a frame (allow a cheat there)",
    )  # fmt: skip
    o.add_argument(
        "--friction", type=float, help=f"the ground's friction coefficient (default {DEFAULT_FRICTION})"
    )
    o.add_argument(
        "--plugin", action="append", metavar="FILE.py", help="load a plugin module of Python cost terms"
    )
    o.add_argument("--summary-json", help="write a summary of the run as JSON")
    o.add_argument("-q", "--quiet", action="store_true", help="no progress or summary on the terminal")
    o.set_defaults(func=cmd_optimize)
    o.add_argument("--animation", help="which animation of a glTF file becomes the keys")
    _up_option(o)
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
    _up_option(r)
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
    c.add_argument(
        "--animation", help="which animation of a glTF file becomes the keys (all: every one, into a glTF)"
    )
    _up_option(c)
    c.add_argument(
        "--fps", type=fps_option,
        help="glTF / BVH: samples per second (default: the scene's fps); auto: the lowest rate that keeps "
        "the motion within 0.5 deg between samples",
    )  # fmt: skip
    c.add_argument(
        "--reduce-keys", type=float, metavar="DEG",
        help="refit dense keys (mocap, baked motion) to few keys within DEG degrees at every frame",
    )  # fmt: skip
    c.set_defaults(func=cmd_convert)
    g = sub.add_parser("gui", help="open the editor (the default command)")
    g.add_argument("scene", nargs="?", default=f"builtin:{DEFAULT}", help="a scene file or builtin:NAME")
    g.add_argument("--animation", help="which animation of a glTF file becomes the keys")
    _up_option(g)
    g.add_argument(
        "--size",
        metavar="WxH",
        help="window size (default: as the window was last closed; at first 1280x720)",
    )
    g.add_argument("--frames", type=int, help="run this many frames, then exit (scripts and tests)")
    g.add_argument("--screenshot", help="with --frames: save the last frame as PNG")
    g.add_argument("--solver-binding", choices=("ctypes", "module"), default="ctypes", help=argparse.SUPPRESS)
    g.add_argument("--worker-nice", type=int, help=argparse.SUPPRESS)  # benchmarks/solver_share.py
    g.add_argument(
        "--worker", choices=WORKERS, default=DEFAULT_WORKER, help=f"where the solver runs ({DEFAULT_WORKER})"
    )
    g.add_argument(
        "--plugin", action="append", metavar="FILE.py", help="load a plugin module of Python cost terms"
    )
    g.set_defaults(func=cmd_gui)
    i = sub.add_parser("info", help="list joints, channels, keys and the parameter count")
    i.add_argument("scene", help="a scene file or builtin:NAME")
    i.add_argument("--cost", action="store_true", help="also evaluate the original motion's torque cost")
    i.add_argument("--animation", help="which animation of a glTF file becomes the keys")
    _up_option(i)
    i.set_defaults(func=cmd_info)
    from optimo_rt.batch.commands import add_batch_parser

    add_batch_parser(sub, o)
    return p


def _up_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--up", choices=UP_AXES, default="auto",
        help="a BVH file's up axis: y (as it is), z (turned to Y up, as Blender writes), auto (default: "
        "z when the skeleton stands along Z)",
    )  # fmt: skip


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    words = list(sys.argv[1:] if argv is None else argv)
    if not words or (words[0] not in COMMANDS and words[0] not in ("-h", "--help")):
        words = ["gui", *words]  # the editor is the default command: `optimo-rt [SCENE] [options]`
    # Stop signals are remembered from here on (optimize stops its run on one and keeps the best); the
    # other commands have nothing to keep and get the usual behaviour back once the command is known.
    # Warnings are held back: the error line, if any, is the only line; after success each comes once.
    with stopping.caught():
        args = parser.parse_args(_dash_values(parser, words))
        if args.command != "optimize" and not getattr(args, "keeps_stop_signals", False):
            try:
                stopping.release()
            except KeyboardInterrupt:  # a Ctrl+C came during start-up
                return _interrupted()
        with warnings.catch_warnings(record=True) as held:
            warnings.simplefilter("default")
            code = _run(args)
        if code == 0:
            for message in dict.fromkeys(f"{w.category.__name__}: {w.message}" for w in held):
                _say(sys.stderr, f"optimo-rt: warning: {message}\n")
        return code


def _run(args: argparse.Namespace) -> int:
    """The command, with every expected failure as one line on stderr (exit 2; 1 for a solver error)."""
    try:
        return int(args.func(args))
    except InputError as e:
        _say(sys.stderr, f"optimo-rt: error: {e.line()}\n")
        return EXIT_INPUT
    except ExportError as e:
        out = getattr(args, "output", None) or ""
        sys.stderr.write(f"optimo-rt: error: {out}: cannot be written in this format: {e}\n")
        return EXIT_INPUT
    except BrokenPipeError:
        # the reader went away (`optimo-rt info X | head`): stop quietly, as other command-line tools do
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except SolverError as e:
        first = str(e).splitlines()[0] if str(e) else "the optimization failed"
        _say(sys.stderr, f"optimo-rt: error: the optimization failed, no output written: {first}\n")
        return 1
    except OSError as e:
        name = getattr(e, "filename", None) or ""
        _say(sys.stderr, f"optimo-rt: error: {name}: {e.strerror or e}\n")
        return EXIT_INPUT
    except KeyboardInterrupt:
        return _interrupted()


def _interrupted() -> int:
    _say(sys.stderr, "\noptimo-rt: interrupted\n")
    return 130


if __name__ == "__main__":
    raise SystemExit(main())
