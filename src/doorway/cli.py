"""Command line: a thin skin over the planner, the verifier, the plotter and the simulation.

Exit codes: 0 success; 1 planning, verification or simulation failed (the work failed); 2 bad
input (a scene or plan file, an option's value, an unwritable output), named in one line;
130 interrupted (Ctrl-C), 143 terminated (SIGTERM), with temporary files removed.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import re
import signal
import sys
import tempfile
import warnings
from importlib import resources
from pathlib import Path

from . import __version__
from . import toolchain_cli as toolchain
from .exceptions import DoorwayError, UsageError
from .plan import Plan, PlanFileError, load_plan, refuse_other_robot, save_plan
from .planning.formulation import FORMULATIONS
from .scene import CONTACT_PLANS, OBJECTIVES, SOLVERS, Scene, load_scene


def _print_plan_summary(scene: Scene, plan: Plan) -> None:
    if plan.verification is None:  # stopped before solving
        print(f"  status {plan.status}  after {(plan.solve_time_s or 0.0) * 1000:.0f} ms")
        return
    v = plan.verification
    opening = math.degrees(plan.theta_door[-1] - scene.door.closed_angle)
    print(
        f"  status {plan.status}  solve {plan.solve_time_s * 1000:.0f} ms  "
        f"iterations {plan.solver.get('iterations', '?')}  duration {plan.duration:.1f} s  "
        f"door opened {opening:+.0f} deg  "
        f"goal error {v.get('goal_distance_m', float('nan')):.3f} m"
        f"  min clearance {v.get('min_clearance_m', float('nan')):+.3f} m"
    )
    built = sum(a.get("build_time_s", 0.0) for a in plan.solver.get("attempts", []))
    if built > 0.2:
        print(
            f"  (of which {built * 1000:.0f} ms built the solver of a new NLP structure; "
            "compiled once per machine, later scenes reuse it)"
        )


def _plan_one(
    scene: Scene,
    out: Path | None,
    plot: Path | None,
    formulation: str | None,
    solver: str | None,
    verbose: bool,
) -> Plan:
    from .planning.planner import plan as run_plan

    print(
        f"{scene.name}: {scene.door_type} door, {scene.robot.drive} base, "
        f"formulation {formulation or scene.planner.formulation}, N = {scene.planner.steps}, "
        f"T = {scene.planner.duration:g} s",
        flush=True,
    )
    result = run_plan(scene, formulation=formulation, solver=solver, verbose=verbose)
    _print_plan_summary(scene, result)
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        save_plan(result, out)
    if plot is not None and len(result.t) > 2:
        from .plot import plot_plan

        plot.parent.mkdir(parents=True, exist_ok=True)
        plot_plan(scene, result, plot)
        if result.status != "solved":
            print(f"  wrote {plot} (figure of the failed plan)")
    return result


PLOT_FORMATS = (".png", ".pdf", ".svg")


def _check_output(path: Path | None, option: str, suffixes: tuple[str, ...] = ()) -> None:
    """Refuse an output ``path`` that cannot be written (before any solving)."""
    if path is None:
        return
    if suffixes and path.suffix.lower() not in suffixes:
        raise UsageError(
            f"{option} {path}: the format is chosen by the suffix; use one of {', '.join(suffixes)}"
        )
    folder = path.parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"{option} {path}: cannot create {folder} ({exc.strerror})") from exc
    if (
        path.is_dir()
        or not os.access(folder, os.W_OK)
        or (path.exists() and not os.access(path, os.W_OK))
    ):
        raise UsageError(f"{option} {path}: cannot be written; choose another path")
    try:  # permissions say little to root or on special file systems (/proc): try it
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        raise UsageError(
            f"{option} {path}: cannot create a file in {folder} (this file system takes no "
            f"new files: {exc.strerror}); choose another path"
        ) from exc


def cmd_plan(args: argparse.Namespace) -> int:
    _check_output(args.output, "-o")
    _check_output(args.plot, "--plot", PLOT_FORMATS)
    _check_output(args.animate, "--animate", (".gif",))
    scene = load_scene(args.scene)
    result = _plan_one(scene, args.output, args.plot, args.formulation, args.solver, args.verbose)
    # ---- toolchain (issue 13): --animate GIF, --json result ----
    written = toolchain.animate(args, scene, result)
    toolchain.report(
        args,
        {
            "scene": scene.name,
            "status": result.status,
            "message": result.message,
            "solve_time_s": result.solve_time_s,
            "duration_s": result.duration,
            "verification": result.verification,
            "files": toolchain.files(written),
        },
    )
    # ---- end toolchain ----
    if result.status != "solved":
        print(f"doorway plan: FAILED: {result.message}", file=sys.stderr)
        if args.output:
            print(
                f"doorway plan: the failed plan was written to {args.output} with "
                f'"status": "failed" for debugging',
                file=sys.stderr,
            )
        return 1
    if args.output:
        print(f"  wrote {args.output}")
    if args.plot:
        print(f"  wrote {args.plot}")
    return 0


def cmd_verify(args: argparse.Namespace) -> int:
    from .verify import verify

    scene = load_scene(args.scene)
    plan = load_plan(args.plan)
    refuse_other_robot(args.plan, plan, scene.robot.to_dict())
    if plan.scene and plan.scene != scene.name:
        print(
            f"note: the plan was made for scene {plan.scene!r}, checking it against {scene.name!r}",
            file=sys.stderr,
        )
    if plan.status != "solved":
        print(
            f"note: the plan file says status {plan.status!r}"
            f"{': ' + plan.message if plan.message else ''}",
            file=sys.stderr,
        )
    if not 1 <= args.substeps <= 1000:
        raise UsageError(
            f"--substeps {args.substeps} must be between 1 and 1000 "
            "(values below 10 are raised to 10)"
        )
    report = verify(scene, plan, substeps=args.substeps)
    width = max(len(c.name) for c in report.checks)
    for c in report.checks:
        mark = "ok  " if c.ok else "FAIL"
        print(f"{mark} {c.name:<{width}}  {c.detail}")
    if not report.ok:
        print(f"doorway verify: FAILED: {report.failure_reason()}", file=sys.stderr)
        return 1
    print(f"doorway verify: plan holds ({len(report.checks)} checks)")
    return 0


def example_scenes() -> list[Path]:
    """The built-in example scene files, sorted by name."""
    folder = resources.files("doorway") / "examples"
    return sorted(Path(str(p)) for p in folder.iterdir() if p.name.endswith(".toml"))


def cmd_demo(args: argparse.Namespace) -> int:
    out_dir: Path = args.output
    out_dir.mkdir(parents=True, exist_ok=True)
    failures = []
    scenes = example_scenes()
    for i, path in enumerate(scenes, 1):
        scene = load_scene(path)
        print(f"[{i}/{len(scenes)}] ", end="")
        result = _plan_one(
            scene,
            out_dir / f"{scene.name}.json",
            out_dir / f"{scene.name}.png",
            args.formulation,
            None,
            False,
        )
        if result.status != "solved":
            failures.append(f"{scene.name}: {result.message}")
    print(
        f"demo: {len(scenes) - len(failures)}/{len(scenes)} scenes solved and verified; "
        f"plans and figures in {out_dir}/"
    )
    for f in failures:
        print(f"doorway demo: FAILED: {f}", file=sys.stderr)
    return 1 if failures else 0


def _has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _require_sim() -> None:
    """Raise a DoorwayError naming the missing package unless the 'sim' extra is installed."""
    try:
        import mujoco  # noqa: F401
        import pink  # noqa: F401
    except ImportError as exc:
        raise DoorwayError(
            f"doorway simulate needs the 'sim' extra ({exc.name} is missing); "
            "install it with: pip install 'doorway[sim]'"
        ) from exc


def _simulate_faults(args: argparse.Namespace):
    """The :class:`~doorway.faults.Faults` of ``doorway simulate``'s fault options."""
    from .faults import KINDS, Faults

    values: dict[str, float | int] = {}
    for kind in KINDS.values():
        text = getattr(args, kind.name)
        if text is not None:
            values.update(kind.parse(text, f"{kind.flag} {text}"))
    return Faults(seed=args.fault_seed, **values)


def cmd_simulate(args: argparse.Namespace) -> int:
    if not _has_display():  # offscreen rendering needs a GL context without a window system
        os.environ.setdefault("MUJOCO_GL", "egl")
    _require_sim()

    from .latency import LatencySettings
    from .simulation import MAX_LATENCY, SimSettings, simulate, write_outputs

    if args.viewer and not _has_display():
        raise UsageError(
            "--viewer needs a display (DISPLAY or WAYLAND_DISPLAY is not set); run without "
            "--viewer to simulate headless and write the video instead"
        )
    if not 5.0 <= args.control_rate <= 1000.0:
        raise UsageError(f"--control-rate {args.control_rate:g} must be in [5, 1000] Hz")
    if args.latency != "auto" and not 0 <= args.latency <= MAX_LATENCY:
        raise UsageError(
            f"--latency {args.latency} must be in [0, {MAX_LATENCY}] control periods, or auto"
        )
    faults = _simulate_faults(args)
    estimation = LatencySettings() if args.latency == "auto" else None
    if estimation is not None and faults.delay > estimation.max_periods:
        most = estimation.max_periods  # [control periods] the most --latency auto finds
        print(
            f"doorway simulate: warning: --delay {faults.delay} is beyond the {most} control "
            f"periods the latency estimate (--latency auto) covers: it will settle at "
            f"{most} at most; give --latency {faults.delay} for a robot that knows it",
            file=sys.stderr,
        )
    if args.output is not None:
        _check_output(args.output / "metrics.json", "-o")
    toolchain.check_simulate_options(args)
    scene = faults.planned_scene(load_scene(args.scene))  # a --closer is the planner's too
    if args.plan is not None:
        plan = _plan_for(scene, args.plan)
    else:
        plan = _plan_one(scene, None, None, None, None, False)
        if plan.status != "solved":
            print(f"doorway simulate: FAILED: planning: {plan.message}", file=sys.stderr)
            return 1
    settings = SimSettings(
        control_rate_hz=args.control_rate,
        tracker=args.tracker,
        tracker_solver=args.tracker_solver,
        faults=faults,
        replan=args.replan == "on",
        latency=0 if estimation is not None else args.latency,
        latency_estimation=estimation,
    )
    live = _LiveViewer() if args.viewer else None
    callback = live.sync if live is not None else None

    # ---- toolchain (issue 13): record the run (replay.json, --mcap), show progress ----
    from .export.replay import SimRecorder

    recorder = SimRecorder()
    progress = toolchain.progress_printer(plan.duration + settings.settle_time, args.quiet)
    callback = toolchain.chain(callback, recorder, progress)
    # ---- end toolchain ----
    video = None
    if not args.no_video and args.output is not None and not args.viewer:
        video = args.output / "video.mp4"
    print(
        f"{scene.name}: simulating {plan.duration:.1f} s of plan + "
        f"{settings.settle_time:g} s ({'with' if video is not None else 'no'} video)",
        flush=True,
    )
    if video is not None:  # rendering takes about ten times as long as the physics
        print("  (rendering the video takes most of the time; --no-video skips it)", flush=True)
    result = simulate(scene, plan, settings, video=video, callback=callback)
    toolchain.finish_progress(progress)  # issue 13
    if live is not None:
        live.close()
    m = result.metrics
    _print_run(m)
    if args.output is not None:
        for path in write_outputs(result, scene, args.output):
            print(f"  wrote {path}")
    # ---- toolchain (issue 13) ----
    extras = toolchain.write_simulate_extras(args, scene, plan, result, recorder)
    for path in extras:
        print(f"  wrote {path}")
    toolchain.report(args, {"metrics": m, "files": toolchain.files(extras)} if args.json else {})
    # ---- end toolchain ----
    if not m["success"]:
        print(f"doorway simulate: FAILED: {_failure(m, settings.goal_tolerance)}", file=sys.stderr)
        return 1
    return 0


def _print_run(m: dict) -> None:
    """The run's outcome in one line, and its first forbidden contacts."""
    print(
        f"  {'success' if m['success'] else 'FAILED'}: door opened {m['max_door_angle_deg']:.1f}"
        f" deg of {m['door_swing_deg']:.0f}, goal error {m['goal_error_m']:.3f} m, "
        f"max base error {m['max_base_error_m']:.3f} m, max grip error "
        f"{m['max_ee_error_m']:.4f} m, {m['collisions']} collisions, "
        f"{m['solver_failures']} solver failures, tracker {m['tracker']}"
        f"{' (' + m['tracker_solver'] + ')' if m.get('tracker_solver') else ''}, "
        f"real-time factor {m['real_time_factor']} (simulated / wall time)"
    )
    if m.get("replans"):
        print(
            f"  replanning: {m['replans']} re-solves, {m['replans_rejected']} rejected (the old "
            f"plan kept), re-solve time p50 {m['replan_solve_ms_p50']} ms, p95 "
            f"{m['replan_solve_ms_p95']} ms"
        )
    elif m.get("replan", "off").startswith("off ("):
        print(f"  replanning: {m['replan']}")
    if m.get("faults", "nominal") != "nominal":
        slips = f"; the grasp slipped {m['slips']} times" if "slip=" in m["faults"] else ""
        print(f"  faults: {m['faults']}{slips}")
    for event in m["collision_events"][:5]:
        print(
            f"  contact at t = {event['t_s']:.2f} s: {event['robot']} with "
            f"{event['environment']} for {event['duration_s']:.2f} s"
        )


def _failure(m: dict, goal_tolerance: float) -> str:
    """Why a run failed, from its metrics (``goal_tolerance`` [m])."""
    reasons = []
    if not m["door_opened"]:
        reasons.append(f"door opened only {m['max_door_angle_deg']:.1f} deg")
    if m["goal_error_m"] > goal_tolerance:
        reasons.append(f"goal error {m['goal_error_m']:.3f} m > {goal_tolerance} m")
    if m["collisions"]:
        reasons.append(f"{m['collisions']} forbidden contacts")
    if m["grasp_time_s"] is None:
        reasons.append("the handle was never grasped")
    if m.get("gave_up_s") is not None:
        reasons.append(
            f"the grasp slipped {m['slips']} times; gave up at t = {m['gave_up_s']:.1f} s (the "
            "base stopped, the arm let go)"
        )
    elif m.get("slips"):
        reasons.append(f"the grasp slipped {m['slips']} times")
    return "; ".join(reasons)


class _LiveViewer:
    """MuJoCo's passive viewer on the running simulation, held to real time."""

    def __init__(self) -> None:
        import time

        self._clock, self._start, self._viewer = time, time.perf_counter(), None

    def sync(self, t: float, world) -> None:  # the simulation's callback, every control period
        if self._viewer is None:
            import mujoco.viewer

            self._viewer = mujoco.viewer.launch_passive(world.model, world.data)
        self._viewer.sync()
        ahead = t - (self._clock.perf_counter() - self._start)  # [s] simulated time ahead
        if ahead > 0:
            self._clock.sleep(ahead)

    def close(self) -> None:
        if self._viewer is not None:
            self._viewer.close()


def _plan_for(scene: Scene, path: Path) -> Plan:
    """The plan file ``path``, refused (exit 2) unless it holds in ``scene`` (as verify checks)."""
    plan = load_plan(path)
    if plan.status != "solved":
        raise PlanFileError(
            f"{path}: the plan file says status {plan.status!r}"
            f"{' (' + plan.message + ')' if plan.message else ''}; the simulator executes "
            "only solved plans: plan the scene again (doorway plan -o), or simulate without --plan"
        )
    toolchain.refuse_foreign_plan(scene, plan, path)
    return plan


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="doorway",
        description=(
            "Plan, verify and simulate door traversal for mobile manipulators (one NLP over "
            "robot and door: CasADi with Fatrop or IPOPT; execution in MuJoCo)."
        ),
    )
    p.add_argument("--version", action="version", version=f"doorway {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    _add_plan_parser(sub)
    _add_verify_parser(sub)
    _add_demo_parser(sub)
    _add_bench_parser(sub)
    _add_simulate_parser(sub)
    # ---- toolchain (issue 13): export, robots, view ----
    toolchain.add_export_parser(sub)
    toolchain.add_robots_parser(sub)
    toolchain.add_view_parser(sub)
    # ---- end toolchain ----
    return p


def _add_plan_parser(sub) -> None:
    """The ``plan`` command."""
    pp = sub.add_parser("plan", help="plan a scene; exit 0 only if solved and verified")
    pp.add_argument("scene", type=Path, help="scene TOML file")
    pp.add_argument("-o", "--output", type=Path, help="write the plan JSON here")
    pp.add_argument(
        "--plot", type=Path, help="write a figure of the plan here (PNG; .pdf or .svg by extension)"
    )
    pp.add_argument(
        "--formulation",
        choices=sorted(FORMULATIONS),
        help="robust (default) or the paper-faithful baseline",
    )
    pp.add_argument(
        "--solver",
        choices=list(SOLVERS),
        help="NLP backend (default auto: Fatrop, IPOPT as the fallback)",
    )
    pp.add_argument("-v", "--verbose", action="store_true", help="show the solver's log")
    toolchain.add_plan_options(pp)  # issue 13: --animate, --frames
    toolchain.add_output_options(pp)  # issue 13: --quiet, --json
    pp.set_defaults(func=cmd_plan)


def _add_verify_parser(sub) -> None:
    """The ``verify`` command."""
    pv = sub.add_parser("verify", help="check a plan against its scene; exit 0 only if it holds")
    pv.add_argument("scene", type=Path, help="scene TOML file the plan was made for")
    pv.add_argument("plan", type=Path, help="plan JSON file written by doorway plan -o")
    pv.add_argument(
        "--substeps",
        type=int,
        default=10,
        help="fine-grid sub-steps per interval (default and minimum 10; raised for every "
        "interval when the longest interval's sub-step would be longer than 0.02 s)",
    )
    pv.set_defaults(func=cmd_verify)


def _add_demo_parser(sub) -> None:
    """The ``demo`` command."""
    pd = sub.add_parser("demo", help="plan the built-in example scenes, write JSONs and PNGs")
    pd.add_argument(
        "-o",
        "--output",
        type=Path,
        default=Path("doorway-demo"),
        help="folder for the plans and figures (default: doorway-demo)",
    )
    pd.add_argument("--formulation", choices=sorted(FORMULATIONS))
    pd.set_defaults(func=cmd_demo)


def _add_bench_parser(sub) -> None:
    """The ``bench`` command (planning, and with --simulate execution under faults)."""
    pb = sub.add_parser(
        "bench",
        help="plan and verify a seeded family of random scenes; exit 0 only if all verify",
    )
    pb.add_argument("--n", type=_positive_int, default=500, help="number of scenes (default 500)")
    pb.add_argument("--seed", type=int, default=0, help="seed of the scene family (default 0)")
    pb.add_argument(
        "-o",
        "--output",
        type=Path,
        default=Path("doorway-bench"),
        help="results folder (default ./doorway-bench)",
    )
    pb.add_argument(
        "--workers", type=_positive_int, default=None, help="worker processes (default: cores)"
    )
    pb.add_argument(
        "--baseline",
        action="store_true",
        help="also plan every scene with the paper-faithful formulation (same run)",
    )
    pb.add_argument(
        "--solver",
        choices=list(SOLVERS),
        default="auto",
        help="backend of the default planner (the baseline is always the paper's IPOPT)",
    )
    pb.add_argument("--objective", choices=list(OBJECTIVES), default="effort")
    pb.add_argument(
        "--contacts",
        choices=list(CONTACT_PLANS),
        default="auto",
        help="[planner] contacts of every scene: auto (default: one grasp, on a pull door a "
        "contact switch when that fails), grasp (one grasp only), switch (pull doors: the "
        "switch only)",
    )
    pb.add_argument(
        "--repeat",
        type=_positive_int,
        default=1,
        help="plan each scene this many times in its worker and report the last, warm run "
        "(its structures declared and their solvers loaded by the first; the first run's "
        "time is kept in first_solve_time_s); default 1",
    )
    pb.add_argument(
        "--simulate",
        action="store_true",
        help="also execute every verified plan in MuJoCo, headless (needs the 'sim' extra; "
        "reach annuli then from the UR10); exit 0 only if every nominal run succeeds (runs "
        "under --faults are measurements and do not change the exit code)",
    )
    pb.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        help="run the scenes on this Dask cluster instead of local worker processes (pip "
        "install 'doorway[dask]'; start workers with `dask worker ADDRESS --nthreads 1`); "
        "--workers is then the cluster's",
    )
    pb.add_argument(
        "--faults",
        nargs="+",
        action="extend",  # --faults given twice: both lists
        metavar="KEY=VALUES",
        help="with --simulate: also run every scene under each of these faults, one group each "
        "(noise=M[,RAD] hinge=M[,RAD] handle=M damping=FACTOR closer=SECONDS slip=NEWTONS "
        "delay=PERIODS wheel_slip=FRACTION; a key twice is two levels); writes faults.png; "
        "the exit code counts the nominal runs only",
    )
    pb.add_argument(
        "--replan",
        metavar="MODES",
        default=None,
        help="with --simulate: run every scene and fault with replanning on (off the plan, the "
        "rest of it re-solved from the measured state, at most at 5 Hz, each new plan "
        "verified), off (the plan replayed open loop), or both side by side (on,off); "
        "default on",
    )
    pb.add_argument(
        "--latency",
        choices=["known", "estimated", "unknown"],
        default=None,
        help="with --simulate: the executor estimates the command latency online from the "
        "wheel encoders and aims the tracker and the IK at where the commands on their way "
        "will have taken the base (estimated, the default), knows a delay fault's latency "
        "and does the same (known), or neither (unknown)",
    )
    pb.set_defaults(func=cmd_bench)


def _add_simulate_parser(sub) -> None:
    """The ``simulate`` command and its fault flags."""
    ps = sub.add_parser(
        "simulate",
        help="execute a plan in MuJoCo with the scene's robot (its [robot] outline, a UR10 at "
        "its arm_mount); exit 0 only on success",
    )
    ps.add_argument("scene", type=Path, help="scene TOML file")
    ps.add_argument("--plan", type=Path, help="execute this plan JSON instead of planning")
    ps.add_argument(
        "-o", "--output", type=Path, help="folder for metrics.json, tracking.png, video.mp4"
    )
    ps.add_argument("--no-video", action="store_true", help="do not render video.mp4")
    ps.add_argument("--viewer", action="store_true", help="live MuJoCo viewer (needs a display)")
    ps.add_argument(
        "--tracker",
        choices=["auto", "mpc", "feedforward"],
        default="auto",
        help="base tracker: the NMPC (mpc), feed-forward + P, or auto (mpc if available)",
    )
    ps.add_argument(
        "--tracker-solver",
        choices=["rti", "fatrop", "ipopt"],  # simulation.NMPC_SOLVERS (not imported: MuJoCo)
        default="rti",
        help="the NMPC's solver: rti, one Gauss-Newton QP per tick, compiled once per machine "
        "when there is a C compiler (the default); fatrop or ipopt, the NLP solved each tick",
    )
    ps.add_argument(
        "--control-rate", type=float, default=25.0, help="IK and tracker rate [Hz] (default 25)"
    )
    from .faults import KINDS

    faults = ps.add_argument_group(
        "faults", "the world and robot unlike the scene says (docs/faults.md; default: none)"
    )
    for kind in KINDS.values():
        faults.add_argument(
            kind.flag,
            metavar=kind.metavar,
            help=f"{kind.help} [{', '.join(kind.units)}]",
        )
    faults.add_argument(
        "--fault-seed", type=int, default=0, help="seed of the noise and of the offsets' signs"
    )
    ps.add_argument(
        "--replan",
        choices=["on", "off"],
        default="on",
        help="when the base (3 cm) or the door (0.05 rad) is off the plan, re-solve the rest "
        "of it from the measured state, at most at 5 Hz, each new plan verified before it is "
        "taken (on, the default), or replay the plan open loop (off)",
    )
    ps.add_argument(
        "--latency",
        type=_latency,
        default="auto",
        metavar="PERIODS|auto",
        help="the robot's command latency [control periods] the executor compensates: the "
        "tracker and the IK aim at where the commands already on their way will have taken "
        "the base; auto (the default): estimated online, from which delay of the commands "
        "best explains the motion the wheel encoders measure; a number: a robot that knows "
        "its latency (0: none)",
    )
    toolchain.add_simulate_options(ps)  # issue 13: --mcap, --export-world, --quiet, --json
    ps.set_defaults(func=cmd_simulate)


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} must be at least 1")
    return value


def _latency(text: str) -> int | str:
    """``simulate --latency``: a whole number of control periods, or auto."""
    if text == "auto":
        return text
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"invalid value: {text!r} (give a whole number of control periods, or auto)"
        ) from None


def _replan_modes(text: str) -> tuple[str, ...]:
    """``bench --replan``'s modes: "on", "off", or both, comma-separated, each once."""
    modes = tuple(m.strip() for m in text.split(","))
    bad = [m for m in modes if m not in ("on", "off")]
    if bad or not modes or len(set(modes)) != len(modes):
        raise UsageError(
            f"--replan {text!r}: give on, off, or both (on,off), each once"
            + (f"; {bad[0]!r} is not one of them" if bad else "")
        )
    return modes


def cmd_bench(args: argparse.Namespace) -> int:
    from .benchmark import BenchmarkSettings, run_benchmark

    settings = BenchmarkSettings(
        n=args.n,
        seed=args.seed,
        workers=args.workers or 0,
        baseline=args.baseline,
        solver=args.solver,
        objective=args.objective,
        contacts=args.contacts,
        simulate=args.simulate,
        repeat=args.repeat,
        faults=tuple(args.faults or ()),
        replan=_replan_modes(args.replan or "on"),
        latency=args.latency or "estimated",
        scheduler=args.scheduler,
    )
    if args.scheduler is not None and not re.fullmatch(r"(tcp|tls|inproc|ws|wss)://\S+",
                                                         args.scheduler):  # fmt: skip
        raise UsageError(
            f"--scheduler {args.scheduler!r}: give a Dask scheduler's address, tcp://HOST:PORT"
        )
    if args.faults and not args.simulate:
        raise UsageError("--faults act on execution; give --simulate too")
    if args.replan is not None and not args.simulate:
        raise UsageError(f"--replan {args.replan} acts on execution; give --simulate too")
    if args.latency is not None and not args.simulate:
        raise UsageError(f"--latency {args.latency} acts on execution; give --simulate too")
    if args.latency == "known" and not any(f.startswith("delay=") for f in args.faults or ()):
        raise UsageError(
            "--latency known compensates a delay fault's latency; give one too (--faults delay=2)"
        )
    if args.faults:
        from .faults import fault_groups

        fault_groups(args.faults)  # a bad or repeated token exits 2 before any work, naming it
    if args.simulate and args.baseline:
        print("doorway bench: error: --simulate and --baseline do not go together; run them "
              "apart", file=sys.stderr)  # fmt: skip
        return 2
    if args.simulate and args.repeat > 1:
        print(f"doorway bench: error: --repeat {args.repeat} times the planner only; it does "
              "not go with --simulate (drop one of them)", file=sys.stderr)  # fmt: skip
        return 2
    if args.simulate:
        _require_sim()
    tty = sys.stderr.isatty()
    what = "runs, {} succeeded" if args.simulate else "plans, {} verified"

    def progress(done: int, total: int, ok: int, elapsed: float) -> None:
        eta = elapsed / done * (total - done)
        bar = "#" * int(30 * done / total)
        line = (
            f"bench [{bar:<30}] {done}/{total} {what.format(ok)}, "
            f"{elapsed:.0f} s elapsed, ~{eta:.0f} s left"
        )
        if tty:
            print("\r" + line, end="" if done < total else "\n", file=sys.stderr, flush=True)
        elif done == total or done % max(1, total // 20) == 0:
            print(line, file=sys.stderr, flush=True)

    print(
        f"doorway bench: {args.n} scenes (seed {args.seed}), solver {args.solver}"
        f"{', with the paper baseline' if args.baseline else ''}"
        f"{', executed in MuJoCo' if args.simulate else ''} -> {args.output}/",
        flush=True,
    )
    result = run_benchmark(args.output, settings, progress)
    print(result.files["summary"].read_text(encoding="utf-8"))
    for name, path in result.files.items():
        print(f"  {name}: {path}")
    if args.simulate:  # under faults, failures are the measurement: the nominal runs count
        nominal = [r for r in result.rows if r.get("fault", "nominal") == "nominal"]
        return 0 if all(r.get("success") for r in nominal) else 1
    return 0 if result.all_verified else 1


class _Terminated(BaseException):
    """SIGTERM, raised in the main thread so that temporary files are removed on the way out."""


def _terminate(signum: int, frame: object) -> None:
    raise _Terminated


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    where = f"doorway {args.command}"

    def one_line(message, category, filename, lineno, file=None, line=None) -> None:
        print(f"{where}: warning: {message}", file=sys.stderr, flush=True)

    previous = signal.getsignal(signal.SIGTERM)
    with warnings.catch_warnings():
        warnings.showwarning = one_line
        try:
            signal.signal(signal.SIGTERM, _terminate)
        except ValueError:  # not the main thread: leave SIGTERM alone
            previous = None
        try:
            return _run(args, where)
        finally:
            if previous is not None:
                signal.signal(signal.SIGTERM, previous)


def _run(args: argparse.Namespace, where: str) -> int:
    try:
        with toolchain.output_mode(args):  # issue 13: --quiet, --json
            return int(args.func(args))
    except DoorwayError as exc:
        print(f"{where}: error: {exc}", file=sys.stderr)
        _json_error(args, str(exc), exc.exit_code)
        return exc.exit_code
    except OSError as exc:  # writing an output file
        message = f"cannot write {exc.filename}: {exc.strerror}"
        print(f"{where}: error: {message}", file=sys.stderr)
        _json_error(args, message, 2)
        return 2
    except KeyboardInterrupt:
        print(f"\n{where}: interrupted", file=sys.stderr)
        return 130
    except _Terminated:
        print(f"{where}: terminated", file=sys.stderr)
        return 143


def _json_error(args: argparse.Namespace, message: str, code: int) -> None:
    """With ``--json``, the error is also the one JSON object on stdout (unless stdout itself
    is what failed, a closed pipe)."""
    if getattr(args, "json", False):
        import json

        with contextlib.suppress(OSError, ValueError):
            print(json.dumps({"error": message, "exit_code": code}), flush=True)


if __name__ == "__main__":
    sys.exit(main())
