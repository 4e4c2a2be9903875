"""Toolchain commands of the CLI: ``export``, ``robots --export``, ``view`` and the options that
``plan`` (``--animate``) and ``simulate`` (``--mcap``, ``--export-world``) gain for them.

Kept apart from :mod:`doorway.cli` so that the command line stays a thin skin: each function
here parses nothing, checks its options' values (bad ones raise :class:`SceneError`, exit 2) and
calls :mod:`doorway.export`.
"""

from __future__ import annotations

import argparse
import contextlib
import difflib
import json
import math
import os
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from .exceptions import SceneError
from .plan import Plan, PlanFileError, load_plan, refuse_other_robot
from .scene import DEFAULT_HANDLE_HEIGHT, HANDLE_HEIGHT_RANGE, Scene, load_scene, write_scene

RUN_MCAP = "run.mcap"


def _examples() -> list[Path]:
    from importlib import resources

    root = resources.files("doorway") / "examples"
    return [Path(str(p)) for p in (*root.iterdir(), *(root / "husky").iterdir())]


def find_scene(plan: Plan, plan_path: Path, scene_path: Path | None) -> Scene:
    """The scene of ``plan``: ``scene_path``, else ``<plan's folder>/<plan.scene>.toml`` or
    ``scene.toml`` there, else the built-in example of that name."""
    if scene_path is not None:
        return load_scene(scene_path)
    candidates = [plan_path.parent / f"{plan.scene}.toml", plan_path.parent / "scene.toml"]
    candidates += [p for p in _examples() if p.name == f"{plan.scene}.toml"]
    for path in candidates:
        if path.is_file():
            scene = load_scene(path)
            if scene.name == plan.scene or path.name == "scene.toml":
                return scene
    raise SceneError(
        f"{plan_path}: the plan is of scene {plan.scene!r} and no scene file of that name is "
        "beside it or among the built-in examples; name it with --scene SCENE.toml"
    )


def refuse_foreign_plan(scene: Scene, plan: Plan, path: str | Path, hint: str = "") -> None:
    """Exit 2 (PlanFileError) unless ``plan`` is for ``scene``'s robot and, when it says it was
    solved, holds in it (the verifier's checks): a plan of another scene is bad input to
    simulate, export and view. A failed plan is only checked for its robot (it is looked at
    to see why it failed). ``hint`` says what to do instead (default: plan this scene)."""
    from .verify import verify

    refuse_other_robot(path, plan, scene.robot.to_dict())
    made_for = f"the plan was made for scene {plan.scene!r}" if plan.scene else "the plan"
    todo = hint or "plan this scene first (doorway plan -o)"
    if plan.status != "solved":
        return
    report = verify(scene, plan)
    if not report.ok:
        raise PlanFileError(
            f"{path}: {made_for} and does not hold in scene {scene.name!r} "
            f"({report.failure_reason()}); {todo}"
        )


def add_export_parser(sub: argparse._SubParsersAction) -> None:
    pe = sub.add_parser(
        "export", help="write a plan as ROS 2 messages in an MCAP file (needs doorway[ros])"
    )
    pe.add_argument("plan", type=Path, help="plan JSON written by doorway plan -o")
    pe.add_argument("--mcap", type=Path, required=True, help="the MCAP file to write")
    pe.add_argument("--scene", type=Path, help="the plan's scene file (default: found by name)")
    pe.add_argument("--rate", type=float, default=20.0, help="samples per second (default 20)")
    add_output_options(pe)
    pe.set_defaults(func=cmd_export)


def add_output_options(p: argparse.ArgumentParser) -> None:
    g = p.add_mutually_exclusive_group()
    g.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    g.add_argument(
        "--json", action="store_true", help="print one JSON object on stdout (logs go to stderr)"
    )


def cmd_export(args: argparse.Namespace) -> int:
    from .export.recording import write_mcap
    from .export.replay import replay_from_plan

    if not 1.0 <= args.rate <= 1000.0:
        raise SceneError(f"--rate {args.rate:g} must be in [1, 1000] samples per second")
    plan = load_plan(args.plan)
    scene = find_scene(plan, args.plan, args.scene)
    refuse_foreign_plan(scene, plan, args.plan, "name the plan's scene with --scene SCENE.toml")
    path = write_mcap(args.mcap, scene, replay_from_plan(plan, args.rate))
    report(args, {"scene": scene.name, "status": plan.status, "files": files([path])})
    return 0


def add_robots_parser(sub: argparse._SubParsersAction) -> None:
    pr = sub.add_parser(
        "robots",
        help="list the robot presets ([robot] preset = NAME); --export DIR writes a URDF and MJCF",
    )
    pr.add_argument("name", nargs="?", help="only this preset (default: all; --export: husky-ur10)")
    pr.add_argument(
        "--export", type=Path, metavar="DIR", help="write the preset's robot as URDF and MJCF"
    )
    add_output_options(pr)
    pr.set_defaults(func=cmd_robots)


def cmd_robots(args: argparse.Namespace) -> int:
    from .robots import PRESETS, describe

    names = list(PRESETS)
    if args.name is not None:
        if args.name not in PRESETS:
            hint = difflib.get_close_matches(args.name, names, n=1)
            extra = f"; did you mean {hint[0]!r}?" if hint else ""
            raise SceneError(
                f"robot preset {args.name!r} is unknown{extra} (known: {', '.join(names)})"
            )
        names = [args.name]
    if args.export is None:
        if not (getattr(args, "json", False) or getattr(args, "quiet", False)):
            print("\n\n".join(describe(PRESETS[n]) for n in names))
        if not getattr(args, "json", False):
            return 0
        heights = (HANDLE_HEIGHT_RANGE[0], DEFAULT_HANDLE_HEIGHT, HANDLE_HEIGHT_RANGE[1])  # [m]
        presets = {
            n: {
                "summary": PRESETS[n].summary,
                "robot_keys_by_handle_height": {
                    f"{h:g}": PRESETS[n].robot_keys(h) for h in heights
                },  # [robot] keys (SI units) for a handle at that height [m]
                "mount_height_m": PRESETS[n].manipulator.mount_height,
                "sources": dict(PRESETS[n].sources),
            }
            for n in names
        }
        report(args, {"robots": names, "presets": presets, "files": []})
        return 0
    from .export.robot_files import export_robot

    name = args.name or "husky-ur10"
    written = export_robot(args.export, PRESETS[name].manipulator)
    report(args, {"robots": [name], "files": files(written)})
    return 0


def files(paths: list[Path]) -> list[dict[str, Any]]:
    return [{"path": str(p), "bytes": p.stat().st_size} for p in paths]


def report(args: argparse.Namespace, result: dict[str, Any]) -> None:
    """The command's result: ``--json`` one object on stdout, else a line per file written."""
    if getattr(args, "json", False):
        from .export.replay import jsonable

        text = json.dumps(jsonable(result), sort_keys=True, allow_nan=False)
        print(text, file=args.stdout, flush=True)
        return
    if getattr(args, "quiet", False):
        return
    for f in result.get("files", []):
        print(f"  wrote {f['path']} ({f['bytes'] / 1024:.0f} KiB)")


# ---- simulate: record the run, write replay.json and the MCAP; progress -----------------------


def add_simulate_options(ps: argparse.ArgumentParser) -> None:
    ps.add_argument(
        "--mcap",
        nargs="?",
        const=True,
        default=None,
        metavar="FILE",
        help=f"write the run as ROS 2 messages in MCAP (default: OUTPUT/{RUN_MCAP})",
    )
    ps.add_argument(
        "--export-world", type=Path, metavar="DIR", help="write the MuJoCo scene as DIR/scene.xml"
    )
    add_output_options(ps)


class _Progress:
    """A simulate callback that shows the simulated time on stderr (as ``bench`` does): a bar
    redrawn in place on a terminal, a line every 5 s of simulated time otherwise."""

    def __init__(self, total_s: float) -> None:
        self.total = max(total_s, 1e-3)
        self.tty = sys.stderr.isatty()
        self.step = 0.5 if self.tty else 5.0  # [s] of simulated time between updates
        self.next = 0.0
        self.shown = False

    def __call__(self, t: float, world: Any) -> None:
        if t + 1e-9 < self.next:
            return
        self.next = t + self.step
        bar = "#" * int(30 * min(1.0, t / self.total))
        door = math.degrees(world.door_angle() - world.scene.door.closed_angle)
        line = f"simulate [{bar:<30}] t = {t:5.1f} s of {self.total:.1f} s, door {door:+.0f} deg"
        end = "" if self.tty else "\n"
        print(("\r" if self.tty else "") + line, end=end, file=sys.stderr, flush=True)
        self.shown = True

    def finish(self) -> None:
        if self.tty and self.shown:
            print(file=sys.stderr, flush=True)


def progress_printer(total_s: float, quiet: bool) -> _Progress | None:
    """The progress callback of ``doorway simulate`` (None with ``--quiet``)."""
    return None if quiet else _Progress(total_s)


def finish_progress(progress: _Progress | None) -> None:
    if progress is not None:
        progress.finish()


def chain(*callbacks: Callable[[float, Any], None] | None) -> Callable[[float, Any], None] | None:
    present = [c for c in callbacks if c is not None]
    if not present:
        return None

    def call(t: float, world: Any) -> None:
        for c in present:
            c(t, world)

    return call


@contextlib.contextmanager
def output_mode(args: argparse.Namespace) -> Iterator[None]:
    """``--json``: everything a command prints goes to stderr, its result to stdout;
    ``--quiet``: what it prints is dropped (errors still go to stderr)."""
    args.stdout = sys.stdout
    if getattr(args, "json", False):
        with contextlib.redirect_stdout(sys.stderr):
            yield
    elif getattr(args, "quiet", False):
        with open(os.devnull, "w") as sink, contextlib.redirect_stdout(sink):
            yield
    else:
        yield


def check_simulate_options(args: argparse.Namespace) -> None:
    if args.mcap is True and args.output is None:
        raise SceneError("--mcap without a file name needs -o DIR (it writes DIR/run.mcap)")


def write_simulate_extras(
    args: argparse.Namespace, scene: Scene, plan: Plan, result: Any, recorder: Any
) -> list[Path]:
    """replay.json, plan.json and scene.toml in the output folder; the MCAP; the world file."""
    from .export.robot_files import export_world
    from .plan import save_plan

    written: list[Path] = []
    replay = recorder.replay(plan, result.metrics, str(args.scene))
    if args.output is not None:
        from .export.replay import REPLAY_FILE, save_replay

        written.append(save_replay(replay, args.output / REPLAY_FILE))
        save_plan(plan, args.output / "plan.json")
        write_scene(scene, args.output / "scene.toml")
        written += [args.output / "plan.json", args.output / "scene.toml"]
    if args.mcap is not None:
        from .export.recording import write_mcap

        target = args.output / RUN_MCAP if args.mcap is True else Path(args.mcap)
        written.append(write_mcap(target, scene, replay))
    if args.export_world is not None:
        from .world import WorldSettings

        world = WorldSettings()
        written += export_world(args.export_world, scene, world)
    return written


# ---- plan --animate -------------------------------------------------------------------------


def add_plan_options(pp: argparse.ArgumentParser) -> None:
    pp.add_argument("--animate", type=Path, metavar="GIF", help="write a top-down GIF of the plan")
    pp.add_argument(
        "--frames", type=int, default=60, help="images in the --animate GIF (default 60)"
    )


def animate(args: argparse.Namespace, scene: Scene, plan: Plan) -> list[Path]:
    if getattr(args, "animate", None) is None or len(plan.t) < 2:
        return []
    from .export.animation import animate_plan

    if not 2 <= args.frames <= 2000:
        raise SceneError(f"--frames {args.frames} must be between 2 and 2000")
    return [animate_plan(scene, plan, args.animate, frames=args.frames)]


# ---- view ------------------------------------------------------------------------------------


def add_view_parser(sub: argparse._SubParsersAction) -> None:
    pv = sub.add_parser(
        "view",
        help="3-D replay of a run or a plan in the browser; --export FILE.html writes it offline",
    )
    pv.add_argument("source", type=Path, help="a simulate output folder, or a scene TOML file")
    pv.add_argument("plan", type=Path, nargs="?", help="plan JSON (with a scene file)")
    pv.add_argument("--export", type=Path, metavar="HTML", help="write a self-contained HTML file")
    pv.add_argument("--port", type=int, default=8080, help="viser server port (default 8080)")
    pv.add_argument(
        "--serve-for",
        type=float,
        default=None,
        metavar="S",
        help="stop the server after S seconds (default: until Ctrl-C)",
    )
    add_output_options(pv)
    pv.set_defaults(func=cmd_view)


def load_view_source(source: Path, plan_path: Path | None) -> tuple[Scene, Any]:
    """(scene, replay) of a simulate output folder or of a scene and a plan file."""
    from .export.replay import REPLAY_FILE, load_replay, replay_from_plan

    if source.is_dir():
        if plan_path is not None:
            raise SceneError(f"{source} is a run folder; give no plan file with it")
        scene_file = source / "scene.toml"
        if not scene_file.is_file():
            raise SceneError(f"{source}: no scene.toml; is it a doorway simulate -o folder?")
        return load_scene(scene_file), load_replay(source / REPLAY_FILE)
    if plan_path is None:
        raise SceneError(f"{source}: a scene file needs a plan file: doorway view SCENE PLAN")
    scene, plan = load_scene(source), load_plan(plan_path)
    refuse_foreign_plan(scene, plan, plan_path, "pass the scene the plan was made for")
    return scene, replay_from_plan(plan)


def cmd_view(args: argparse.Namespace) -> int:
    scene, replay = load_view_source(args.source, args.plan)
    if args.export is not None:
        from .export.static_view import write_html

        path = write_html(args.export, scene, replay)
        report(args, {"scene": scene.name, "files": files([path])})
        return 0
    if not 1 <= args.port <= 65535:
        raise SceneError(f"--port {args.port} must be in 1..65535")
    from .export.viewer import serve

    serve(scene, replay, port=args.port, duration_s=args.serve_for)
    return 0
