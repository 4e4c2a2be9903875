"""Benchmark: a seeded family of random door scenes, planned and verified in worker processes.

:func:`random_scene` draws one scene from the family described in ``benchmarks/README.md``
(push and pull, both hinge sides, any wall pose, corridor boxes and disc obstacles that leave a
way through, unicycle and omni bases); every scene passes the ordinary scene validation and is
written as an ordinary scene file, so any row of the results can be replayed with
``doorway plan``. :func:`run_benchmark` plans every scene with the default planner (and, with
``baseline=True``, with the paper-faithful formulation on the same scenes in the same run) and
writes ``results.csv``, ``summary.md`` and ``benchmark.png``.
"""

from __future__ import annotations

import csv
import itertools
import math
import multiprocessing
import os
import signal
import time
import zlib
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .exceptions import DoorwayError, SceneError
from .planning.planner import plan as make_plan
from .planning.planner import with_planner
from .planning.solvers import SUCCESS_STATUSES
from .scene import DEFAULT_STEPS, Scene, dumps_toml, load_scene, parse_scene

STEPS = DEFAULT_STEPS  # [-] horizon N of every generated scene (the planner's default)
BASELINE = "paper"


@dataclass(frozen=True)
class FamilySettings:
    """Ranges of the scene family (see benchmarks/README.md)."""

    width: tuple[float, float] = (0.80, 1.30)  # [m] door width
    handle_fraction: tuple[float, float] = (0.70, 0.95)  # [-] handle distance / width
    r_min: tuple[float, float] = (0.30, 0.40)  # [m] reach annulus inner radius
    r_max: tuple[float, float] = (0.80, 1.30)  # [m] reach annulus outer radius
    radius: tuple[float, float] = (0.25, 0.40)  # [m] base radius R
    safety_margin: float = 0.05  # [m] d_s
    width_slack: float = 0.05  # [m] width >= 2 (R + d_s) + this
    swing_deg: tuple[float, float] = (85.0, 100.0)  # [deg] |open angle|
    start_distance: tuple[float, float] = (1.2, 3.0)  # [m] start to the wall line
    goal_distance: tuple[float, float] = (1.2, 3.0)  # [m] goal beyond the wall line
    lateral: float = 1.0  # [m] |offset| of start and goal along the wall from the doorway centre
    position: float = 5.0  # [m] |coordinate| of the doorway centre
    corridor_probability: float = 0.3  # [-] chance of a [bounds] box
    obstacles: tuple[int, int] = (0, 3)  # disc count range
    no_obstacle_probability: float = 0.4  # [-] chance of a scene without discs
    disc_radius: tuple[float, float] = (0.10, 0.30)  # [m]
    omni_probability: float = 0.25  # [-]
    max_speed: float = 0.6  # [m/s]
    max_turn_rate: float = 1.0  # [rad/s]
    max_door_rate: float = 0.6  # [rad/s]
    # robot kinds: a disc of ``radius``, a rectangle footprint with the arm somewhere on it, the
    # husky-ur10 preset (the rest of the unit interval: discs)
    polygon_probability: float = 1.0 / 6.0  # [-]
    preset_probability: float = 1.0 / 6.0  # [-]
    preset: str = "husky-ur10"
    footprint_length: tuple[float, float] = (0.5, 1.0)  # [m] rectangle along the base's x
    footprint_width: tuple[float, float] = (0.4, 0.7)  # [m] rectangle across
    mount_inset: float = 0.12  # [m] arm mount at least this far inside the rectangle's edges
    footprint_door_width: tuple[float, float] = (0.80, 1.00)  # [m] doors of footprint robots
    footprint_safety_margin: float = 0.04  # [m] d_s of footprint robots (the preset's)
    arm_reach: bool = False  # every robot's reach is the UR10's at the handle height and every
    # robot has the planar arm model (bench --simulate: every simulated robot carries the UR10)


ROBOT_KINDS = ("disc", "polygon", "preset")


def robot_kind(scene: Scene) -> str:
    """ "disc", "polygon" or the preset's name: the robot column of the results."""
    r = scene.robot
    if r.preset is not None:
        return r.preset
    return "disc" if r.footprint is None else "polygon"


def random_scene(
    rng: np.random.Generator, name: str, family: FamilySettings = FamilySettings()
) -> Scene:
    """One valid scene of the family (drawn again until the scene validation accepts it)."""
    for _ in range(100):
        data = _draw(rng, name, family)
        try:
            return parse_scene(data, source=name, default_name=name)
        except SceneError:
            continue
    raise DoorwayError(f"the scene family rejected 100 draws in a row for {name}; widen it")


def scene_data(scene: Scene) -> dict[str, Any]:
    """The scene's TOML tables, with the robot's ``preset`` name kept (``Scene.to_toml_dict``
    writes the resolved keys only; with the name, a replayed scene is the preset's again)."""
    data = scene.to_toml_dict()
    if scene.robot.preset is not None:
        data["robot"] = {"preset": scene.robot.preset, **data["robot"]}
    return data


def write_family_scene(scene: Scene, path: Path) -> None:
    """Write a generated scene as an ordinary scene file (:func:`scene_data`)."""
    path.write_text(dumps_toml(scene_data(scene)), encoding="utf-8")


def generate_scenes(n: int, seed: int, family: FamilySettings = FamilySettings()) -> list[Scene]:
    """``n`` scenes named ``scene-0000`` ...; the same ``(n, seed)`` gives the same scenes."""
    rng = np.random.default_rng(seed)
    return [random_scene(rng, f"scene-{i:04d}", family) for i in range(n)]


def _draw(rng: np.random.Generator, name: str, f: FamilySettings) -> dict[str, Any]:
    """Draw in the doorway's frame (wall on the y axis, start at x < 0), then move rigidly."""
    u = rng.uniform
    robot, shape, reach_out, drive = _draw_robot(rng, f)
    margin = robot.get("safety_margin", 0.0) or _preset_margin(f)
    clear = shape.circumradius + margin  # obstacles and lanes keep the whole outline's room
    widths = f.width if shape.is_disc else f.footprint_door_width
    w_lo = max(widths[0], shape.passing_width(drive) + 2.0 * margin + f.width_slack)
    width = u(w_lo, max(w_lo, widths[1]))
    r_max = reach_out
    handle = width * u(*f.handle_fraction)
    hinge_low = rng.random() < 0.5  # hinge at -y (panel closed along +y) or at +y
    hinge = np.array([0.0, -0.5 * width if hinge_low else 0.5 * width])
    closed = 0.5 * math.pi if hinge_low else -0.5 * math.pi
    pull = rng.random() < 0.5
    swing = math.radians(u(*f.swing_deg))
    # a counter-clockwise swing of a panel closed along +y moves it toward -x (the start side)
    toward_start = 1.0 if hinge_low else -1.0
    swing *= toward_start if pull else -toward_start
    start = np.array([-u(*f.start_distance), u(-f.lateral, f.lateral)])
    goal = np.array([u(*f.goal_distance), u(-f.lateral, f.lateral)])
    h_start, h_goal = u(-math.pi, math.pi), u(-math.pi, math.pi)

    discs: list[tuple[np.ndarray, float]] = []
    n_discs = 0
    if rng.random() >= f.no_obstacle_probability:
        n_discs = int(rng.integers(max(1, f.obstacles[0]), f.obstacles[1] + 1))
    route = np.array([start, [-1.0, 0.0], [0.0, 0.0], [1.0, 0.0], goal])
    for _ in range(40):
        if len(discs) == n_discs:
            break
        rd = u(*f.disc_radius)
        c = np.array([u(-3.5, 3.5), u(-2.5, 2.5)])
        if _is_free_for_disc(c, rd, route, hinge, width, clear, r_max, start, goal, discs):
            discs.append((c, rd))

    # rigid motion: any wall orientation and position
    phi = u(-math.pi, math.pi)
    shift = np.array([u(-f.position, f.position), u(-f.position, f.position)])
    rot = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])

    def move(p: np.ndarray) -> list[float]:
        q = rot @ p + shift
        return [float(q[0]), float(q[1])]

    data: dict[str, Any] = {
        "name": name,
        "robot": robot,
        "door": {
            "hinge": move(hinge),
            "closed_angle_deg": math.degrees(closed + phi),
            "open_angle_deg": math.degrees(swing),
            "width": width,
            "handle_distance": handle,
        },
        "start": {"pose": [*move(start), math.degrees(h_start + phi)]},
        "goal": {"pose": [*move(goal), math.degrees(h_goal + phi)]},
        "planner": {"duration": _duration(start, goal, width, abs(swing), f), "steps": STEPS},
    }
    if discs:
        data["obstacles"] = [{"center": move(c), "radius": r} for c, r in discs]
    if rng.random() < f.corridor_probability:
        far_jamb = hinge + np.array([0.0, width if hinge_low else -width])
        pts = np.array([move(p) for p in (start, goal, hinge, far_jamb)])
        pad = clear + max(r_max, width) + 0.6
        lo, hi = pts.min(axis=0) - pad, pts.max(axis=0) + pad
        data["bounds"] = {"x": [float(lo[0]), float(hi[0])], "y": [float(lo[1]), float(hi[1])]}
    return data


def _preset_margin(f: FamilySettings) -> float:
    from .robots import PRESETS

    return PRESETS[f.preset].safety_margin


def _draw_robot(
    rng: np.random.Generator, f: FamilySettings
) -> tuple[dict[str, Any], Any, float, str]:
    """``[robot]`` keys of one robot of the family, its outline (a ``Footprint``), its outer
    reach from the base centre (the arm mount's offset added) [m] and its drive."""
    from .footprint import Footprint
    from .robots import PRESETS

    u = rng.uniform
    kind = rng.random()
    drive = "omni" if rng.random() < f.omni_probability else "unicycle"
    limits = {"max_speed": f.max_speed, "max_turn_rate": f.max_turn_rate,
              "max_door_rate": f.max_door_rate}  # fmt: skip
    arm = PRESETS[f.preset].reach(0.95) if f.arm_reach else None
    if kind < f.preset_probability:
        preset = PRESETS[f.preset]
        shape = Footprint.polygon(preset.footprint)
        reach_out = preset.reach(0.95)[1] + math.hypot(*preset.arm_mount)
        return {"preset": f.preset}, shape, reach_out, preset.drive
    reach = [u(*f.r_min), u(*f.r_max)] if arm is None else [u(arm[0], arm[0] + 0.1), arm[1]]
    if kind < f.preset_probability + f.polygon_probability:
        hx, hy = u(*f.footprint_length) / 2, u(*f.footprint_width) / 2
        inset = f.mount_inset
        mount = [u(-hx + inset, hx - inset), u(-hy + inset, hy - inset)]
        preset = PRESETS[f.preset]
        robot = {
            "drive": drive,
            "footprint": [[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]],
            "arm_mount": mount,
            "arm_radius": preset.arm_radius,
            "safety_margin": f.footprint_safety_margin,
            "reach": list(preset.reach(0.95) if arm is None else arm),
            **limits,
        }
        shape = Footprint.polygon(robot["footprint"])
        return robot, shape, robot["reach"][1] + math.hypot(*mount), drive
    radius = u(*f.radius)
    robot = {"drive": drive, "radius": radius, "safety_margin": f.safety_margin,
             "reach": reach, **limits}  # fmt: skip
    if arm is not None:  # the simulated robot carries the UR10 at its centre: plan for it
        robot["arm_radius"] = PRESETS[f.preset].arm_radius
    return robot, Footprint.disc(radius), reach[1], drive


def _is_free_for_disc(c, rd, route, hinge, width, clear, r_max, start, goal, discs) -> bool:
    """A disc may go where it leaves the doorway, its approaches and the door's room free."""
    doorway_mid = hinge + np.array([0.0, width if hinge[1] < 0 else -width]) * 0.5
    if np.linalg.norm(c - doorway_mid) < width + r_max + clear + rd + 0.3:
        return False  # the room to hold the handle while the door swings, both sides
    if abs(c[0]) < rd + 0.05:
        return False  # on the wall line
    for p in (start, goal):
        if np.linalg.norm(c - p) < clear + rd + 0.4:
            return False
    for a, b in itertools.pairwise(route):
        v, wv = b - a, c - a
        t = np.clip(wv @ v / (v @ v), 0.0, 1.0)
        if np.linalg.norm(wv - t * v) < 2.0 * clear + rd + 0.1:
            return False  # a lane of two robot widths along the straight route stays free
    return all(np.linalg.norm(c - o) > rd + r + 2.0 * clear + 0.1 for o, r in discs)


def _duration(start, goal, width, swing, f: FamilySettings) -> float:
    """A horizon T comfortably above the fastest possible traversal (multiple of 5 s, >= 20 s)."""
    path = np.linalg.norm(start) + np.linalg.norm(goal) + 2.0 * width
    fastest = path / f.max_speed + swing / f.max_door_rate
    return float(max(20.0, 5.0 * math.ceil(2.0 * fastest / 5.0)))


# ---- running --------------------------------------------------------------------------------


@dataclass(frozen=True)
class BenchmarkSettings:
    n: int = 500  # [-] scenes
    seed: int = 0
    workers: int = 0  # [-] worker processes; 0 = one per core
    baseline: bool = False  # also plan every scene with the paper-faithful formulation
    solver: str = "auto"
    objective: str = "effort"  # [planner] objective written into every scene
    contacts: str = "auto"  # [planner] contacts written into every scene
    simulate: bool = False  # also execute every verified plan in MuJoCo (doorway simulate)
    repeat: int = 1  # [-] plan each scene this many times in its worker; the last one's row
    # with simulate: fault groups (doorway.faults tokens, "noise=0.02,0.035"), each executed on
    # every scene beside a nominal group
    faults: tuple[str, ...] = ()
    # with simulate: each run once per mode, "on" (re-solved from the measured state,
    # doorway.planning.replan) and/or "off" (the plan replayed open loop)
    replan: tuple[str, ...] = ("on",)
    # with simulate: "estimated", every run's executor estimates its command latency online
    # (SimSettings.latency_estimation, doorway.latency; as doorway simulate does by default),
    # "known", it compensates the delay fault's periods (SimSettings.latency: a robot whose
    # command latency was measured), or "unknown", neither
    latency: str = "estimated"
    scheduler: str | None = None  # a Dask scheduler's address (tcp://HOST:PORT); None: local


@dataclass
class BenchmarkResult:
    rows: list[dict[str, Any]]
    settings: BenchmarkSettings
    wall_time_s: float  # [s]
    files: dict[str, Path] = field(default_factory=dict)

    @property
    def all_verified(self) -> bool:
        return all(r["verified"] for r in self.rows)


COLUMNS = (
    "scene",
    "door_type",
    "drive",
    "hinge_side",
    "obstacles",
    "corridor",
    "solver",
    "solved",
    "verified",
    "solve_time_s",
    "verify_time_s",
    "build_time_s",
    "declare_time_s",
    "iterations",
    "cost",
    "attempts",
    "plan_duration_s",
    "duration_lower_bound_s",
    "duration_strict_lower_bound_s",
    "min_clearance_m",
    "reach_violation_m",
    "contacts",
    "message",
)
BASELINE_COLUMNS = ("solved", "verified", "solve_time_s", "iterations", "message")
SIM_COLUMNS = (
    "scene",
    "fault",
    "fault_kind",
    "fault_level",
    "fault_seed",
    "replan",
    "latency_periods",
    "door_type",
    "robot",
    "drive",
    "hinge_side",
    "obstacles",
    "verified",
    "solve_time_s",
    "contacts",
    "success",
    "first_contact",
    "first_contact_t_s",
    "collisions",
    "door_angle_deg",
    "door_swing_deg",
    "goal_error_m",
    "max_base_error_m",
    "mean_base_error_m",
    "max_ee_error_m",
    "grasped",
    "regrasps",
    "slips",
    "solver_failures",
    "replans",
    "replans_rejected",
    "replan_solve_ms_p50",
    "replan_solve_ms_p95",
    "sim_time_s",
    "real_time_factor",
    "message",
)


def duration_lower_bound(scene: Scene, x: np.ndarray, y: np.ndarray) -> float:
    """Path length / v_max + |open angle| / omega_door,max [s] for a base path (x, y).

    The issue's reference time. It is not a strict bound: the base keeps moving while the door
    swings, so a plan can be faster; :func:`duration_strict_lower_bound` is one.
    """
    length = float(np.hypot(np.diff(x), np.diff(y)).sum())
    return length / scene.robot.max_speed + abs(scene.door.swing) / scene.robot.max_door_rate


def duration_strict_lower_bound(scene: Scene, x: np.ndarray, y: np.ndarray) -> float:
    """max(path length / v_max, |open angle| / omega_door,max) [s]: no plan on (x, y) is faster."""
    length = float(np.hypot(np.diff(x), np.diff(y)).sum())
    return max(length / scene.robot.max_speed, abs(scene.door.swing) / scene.robot.max_door_rate)


def _scene(path: str | Scene) -> Scene:
    """The scene of a job: a file's (local workers) or the scene itself (a Dask cluster's
    workers, which need not share the file system: read by the client from the same file)."""
    return path if isinstance(path, Scene) else load_scene(path)


def run_one(path: str | Scene, solver: str = "auto") -> dict[str, Any]:
    """Plan (and verify) one scene file; one results row."""
    scene = _scene(path)
    p = make_plan(scene, solver=solver)
    ver = p.verification or {}
    row: dict[str, Any] = {
        "scene": scene.name,
        "door_type": scene.door_type,
        "drive": scene.robot.drive,
        "hinge_side": _hinge_side(scene),
        "obstacles": len(scene.obstacles),
        "corridor": scene.bounds is not None,
        "solver": p.solver.get("name", solver),  # the backend of the returned plan
        "solved": p.solver.get("return_status") in SUCCESS_STATUSES,  # the returned plan's solve
        "verified": p.status == "solved",
        "solve_time_s": p.solve_time_s,
        "verify_time_s": p.solver.get("verify_time_s", 0.0),
        # [s] of solve_time_s spent on new structures, once per structure and worker process:
        # declaring the template, compiling the solver (or loading it from the cache)
        "build_time_s": float(
            sum(a.get("build_time_s", 0.0) for a in p.solver.get("attempts", []))
        ),
        # [s] of build_time_s that declared templates (counted in the planning time until
        # 2026-12-22)
        "declare_time_s": float(
            sum(a.get("declare_time_s", 0.0) for a in p.solver.get("attempts", []))
        ),
        "iterations": sum(a.get("iterations", 0) for a in p.solver.get("attempts", [])),
        "attempts": len(p.solver.get("attempts", [])),
        "cost": p.solver.get("cost", float("nan")),  # the returned plan's NLP cost
        "plan_duration_s": float(p.t[-1]),
        "duration_lower_bound_s": duration_lower_bound(scene, p.x, p.y),
        "duration_strict_lower_bound_s": duration_strict_lower_bound(scene, p.x, p.y),
        "min_clearance_m": ver.get("min_clearance_m"),
        "reach_violation_m": ver.get("max_reach_violation_m"),
        "contacts": schedule_name(p),
        "message": p.message,
    }
    return row


def run_repeated(path: str | Scene, solver: str = "auto", repeat: int = 1) -> dict[str, Any]:
    """:func:`run_one` ``repeat`` times in this process: the last row, warm (its scene's
    structures declared and their solvers loaded by the first run), with the first run's
    planning time beside it (``first_solve_time_s``, ``first_build_time_s``,
    ``first_declare_time_s``)."""
    first = row = run_one(path, solver)
    for k in range(2, repeat + 1):
        try:
            row = run_one(path, solver)
        except Exception as exc:  # keep the first run's row, say which repeat crashed
            row = {**first, "message": f"{first['message']} (repeat {k} crashed: {exc!r})"}
            break
    if repeat > 1:
        row["first_solve_time_s"] = first["solve_time_s"]
        row["first_build_time_s"] = first["build_time_s"]
        row["first_declare_time_s"] = first["declare_time_s"]
    return row


def schedule_name(p) -> str:
    """The plan's contact schedule in a word: "grasp" (one start-side grasp), "grasp+grasp" (a
    switch to the goal-side handle), "grasp+push"; "-" without a door motion."""
    return "+".join(c.mode for c in p.contacts) or "-"


def fault_columns(name: str, token: str, seed: int, replan: str = "on"):
    """(the :class:`~doorway.faults.Faults` of one run, its row's fault columns) for the scene
    ``name``, one ``--faults`` token (empty: nominal), the bench's ``seed`` and the run's
    ``replan`` mode ("on" or "off"): the draws are seeded from the scene's name and ``seed``
    (the same whichever worker runs it, and for both modes)."""
    from .faults import Faults, magnitude, parse_fault

    faults = Faults(
        seed=zlib.crc32(f"{name}/{seed}".encode()), **(parse_fault(token) if token else {})
    )
    kind, level = magnitude(faults)
    return faults, {
        "fault": faults.label,
        "fault_kind": kind,
        "fault_level": level,
        "fault_seed": faults.seed,  # doorway simulate --fault-seed repeats the run
        "replan": replan,
    }


def run_simulated(
    path: str | Scene,
    solver: str = "auto",
    fault: str = "",
    seed: int = 0,
    replan: str = "on",
    latency: str = "estimated",
) -> dict[str, Any]:
    """Plan, verify and (if verified) execute one scene file in MuJoCo headless; one row.

    ``fault``: one ``--faults`` token (empty: nominal), its draws seeded from ``seed`` and the
    scene's name (the same whichever worker runs it); ``latency`` "known": the executor
    compensates the fault's delay (``SimSettings.latency``), "estimated": the latency it
    estimates online (``SimSettings.latency_estimation``), "unknown": none. The row's
    ``latency_periods`` is the latency compensated at the run's end."""
    from .latency import LatencySettings
    from .simulation import SimSettings, simulate

    faults, columns = fault_columns(_scene(path).name, fault, seed, replan)
    known = faults.delay if latency == "known" else 0  # [control periods] compensated
    columns["latency_periods"] = known
    estimation = LatencySettings() if latency == "estimated" else None
    scene = faults.planned_scene(_scene(path))  # a closer fault's closer is the planner's too
    p = make_plan(scene, solver=solver)
    row: dict[str, Any] = {
        "scene": scene.name,
        **columns,
        "door_type": scene.door_type,
        "robot": robot_kind(scene),
        "drive": scene.robot.drive,
        "hinge_side": _hinge_side(scene),
        "obstacles": len(scene.obstacles),
        "verified": p.status == "solved",
        "solve_time_s": p.solve_time_s,
        "contacts": schedule_name(p),
        "success": False,
        "message": p.message,
    }
    if not row["verified"]:
        row["first_contact"] = "not verified"
        return row
    settings = SimSettings(
        faults=faults, replan=replan == "on", latency=known, latency_estimation=estimation
    )
    m = simulate(scene, p, settings).metrics
    first = m["collision_events"][0] if m["collision_events"] else None
    row.update(
        success=m["success"],
        first_contact="-" if first is None else f"{first['robot']} / {first['environment']}",
        first_contact_t_s=None if first is None else first["t_s"],
        collisions=m["collisions"],
        door_angle_deg=m["max_door_angle_deg"],  # the widest opening of the run
        door_swing_deg=m["door_swing_deg"],
        goal_error_m=m["goal_error_m"],
        max_base_error_m=m["max_base_error_m"],
        mean_base_error_m=m["mean_base_error_m"],
        max_ee_error_m=m["max_ee_error_m"],
        grasped=m["grasp_time_s"] is not None,
        regrasps=m["regrasps"],
        slips=m["slips"],
        solver_failures=m["solver_failures"],
        replans=m["replans"],
        replans_rejected=m["replans_rejected"],
        replan_solve_ms_p50=m["replan_solve_ms_p50"],
        replan_solve_ms_p95=m["replan_solve_ms_p95"],
        sim_time_s=m["sim_time_s"],
        real_time_factor=m["real_time_factor"],
        latency_periods=m["latency_periods"],
    )
    return row


def run_baseline(path: str | Scene) -> dict[str, Any]:
    """The paper's setup on one scene file: its formulation, a straight-line guess, IPOPT."""
    scene = _scene(path)
    b = make_plan(with_planner(scene, formulation=BASELINE, objective="effort"), solver="ipopt")
    return {
        "scene": scene.name,
        "baseline_solved": b.solver.get("return_status") in SUCCESS_STATUSES,
        "baseline_verified": b.status == "solved",
        "baseline_solve_time_s": b.solve_time_s,
        "baseline_iterations": b.solver.get("iterations", 0),
        "baseline_message": b.message,
    }


def _hinge_side(scene: Scene) -> str:
    """ "left" / "right": the hinge's side of the doorway for a robot at the start facing it."""
    d = scene.door
    ex, ey = math.cos(d.closed_angle), math.sin(d.closed_angle)  # hinge -> free edge
    nx, ny = d.normal
    fx, fy = -scene.start_side * nx, -scene.start_side * ny  # from the start toward the wall
    left = (-fy, fx)
    # the hinge lies at -e from the doorway's middle: on the left when e points right
    return "left" if ex * left[0] + ey * left[1] < 0 else "right"


Job = tuple[str, str, str, int, str, int, str, str]  # path, solver, kind, repeat, fault
# token, seed, replan mode, latency ("known", "estimated" or "unknown")


def _worker(job: Job) -> dict[str, Any]:
    path, solver, kind, repeat, fault, seed, replan, latency = job
    try:
        if kind == "simulate":
            return run_simulated(path, solver, fault, seed, replan, latency)
        if kind == "baseline":
            return run_baseline(path)
        return run_repeated(path, solver, repeat)
    except Exception as exc:  # a crash is a failed row with its reason, never a lost row
        name = path.name if isinstance(path, Scene) else Path(path).stem
        if kind == "baseline":
            return {"scene": name, "baseline_verified": False, "baseline_message": repr(exc)}
        return {
            "scene": name,
            **(fault_columns(name, fault, seed, replan)[1] if kind == "simulate" else {}),
            "solved": False,
            "verified": False,
            "success": False,
            "first_contact": "crash",
            "message": f"crash: {exc!r}",
        }


def run_benchmark(
    out_dir: str | Path,
    settings: BenchmarkSettings = BenchmarkSettings(),
    progress: Callable[[int, int, int, float], None] | None = None,
) -> BenchmarkResult:
    """Generate, plan and verify ``settings.n`` scenes; write the results into ``out_dir``.

    With ``settings.simulate`` every verified plan is also executed in MuJoCo (headless); the
    scenes then come from the family with the UR10's reach for every robot (``arm_reach``), and
    the progress callback counts successful runs instead of verified plans.
    """
    out = Path(out_dir)
    scene_dir = out / "scenes"
    scene_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    family = FamilySettings(arm_reach=settings.simulate)
    for scene in generate_scenes(settings.n, settings.seed, family):
        if settings.objective != "effort":
            scene = with_planner(scene, objective=settings.objective)
        if settings.contacts == "grasp" or (
            settings.contacts == "switch" and scene.door_type == "pull"
        ):  # a push door has one schedule (a switch there is refused as bad input)
            scene = with_planner(scene, contacts=settings.contacts)
        path = scene_dir / f"{scene.name}.toml"
        write_family_scene(scene, path)
        paths.append(str(path))
    workers = settings.workers or os.cpu_count() or 1
    # two passes over the same worker pool: every scene with the default planner, then every
    # scene with the baseline, so neither disturbs the other's timing (interleaved, the
    # baseline's long IPOPT runs evicted the default planner from the caches: +38 % median)
    kind = "simulate" if settings.simulate else "plan"
    groups = ["", *settings.faults] if settings.simulate else [""]
    modes = settings.replan if settings.simulate else ("off",)
    jobs = [(p, settings.solver, kind, settings.repeat, g, settings.seed, r, settings.latency)
            for p in paths for g in groups for r in modes]  # fmt: skip
    passes: list[list[Job]] = [jobs]
    if settings.baseline:
        passes.append([(p, settings.solver, "baseline", 1, "", settings.seed, "off", "unknown")
                       for p in paths])  # fmt: skip
    total = sum(len(jobs) for jobs in passes)
    t0 = time.perf_counter()
    by_scene: dict[tuple[str, str, str], dict[str, Any]] = {}  # (scene, fault, replan) -> row
    ok = 0
    rows_in = (
        _map(passes, workers)
        if settings.scheduler is None
        else _map_dask(passes, settings.scheduler)
    )
    for done, row in enumerate(rows_in, start=1):
        key = (row["scene"], row.get("fault", "nominal"), row.get("replan", "off"))
        by_scene.setdefault(key, {}).update(row)
        ok += bool(row.get("success" if settings.simulate else "verified", False))
        if settings.simulate:  # runs are long: the rows so far are on disk at any time
            write_rows([by_scene[k] for k in sorted(by_scene)], out / "results.csv",
                       SIM_COLUMNS)  # fmt: skip
        if progress:
            progress(done, total, ok, time.perf_counter() - t0)
    wall = time.perf_counter() - t0
    rows = [by_scene[k] for k in sorted(by_scene)]
    result = BenchmarkResult(rows, settings, wall)
    if settings.simulate:
        result.files["results"] = write_rows(rows, out / "results.csv", SIM_COLUMNS)
        result.files["summary"] = out / "summary.md"
        result.files["summary"].write_text(simulation_summary(result), encoding="utf-8")
        if settings.faults:
            result.files["figure"] = plot_faults(rows, out / "faults.png")
        return result
    result.files["results"] = write_csv(rows, out / "results.csv", settings.baseline)
    result.files["summary"] = out / "summary.md"
    result.files["summary"].write_text(summary_markdown(result), encoding="utf-8")
    result.files["figure"] = plot_benchmark(rows, out / "benchmark.png", settings.baseline)
    return result


def _map(passes: list[list[Job]], workers: int) -> Iterable[dict[str, Any]]:
    """Rows of every job, pass after pass (a pass ends before the next one starts)."""
    if workers <= 1:
        for jobs in passes:
            yield from map(_worker, jobs)
        return
    # not "fork": a process that has run threads (BLAS, a test runner, a viewer) can hold a lock
    # in one of them at the fork, and the child waits on it for ever (seen once in `make test`:
    # a worker blocked in futex_wait for 27 min). The fork server forks from a clean process
    # that has imported doorway once, so workers still start in milliseconds.
    if "forkserver" in multiprocessing.get_all_start_methods():
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(["doorway.benchmark"])
    else:
        ctx = multiprocessing.get_context("spawn")
    pool = ctx.Pool(workers, initializer=_worker_signals)
    try:
        for jobs in passes:
            yield from pool.imap_unordered(_worker, jobs, chunksize=1)
    except BaseException:  # Ctrl-C, an error, a consumer that stops early: stop the workers
        pool.terminate()
        raise
    # not terminate(), which `with Pool` calls: the main process takes the task queue's lock
    # and signals the workers, and one idle worker was left waiting on that lock for ever
    # (once in about 15 runs of `doorway bench`, 2026-12-17: every row in, the command hung)
    pool.close()  # the workers leave on the end-of-tasks sentinels
    pool.join()


DASK_TIMEOUT = "20s"  # how long the client tries to reach the scheduler


def _map_dask(passes: list[list[Job]], address: str) -> Iterable[dict[str, Any]]:
    """Rows of every job, pass after pass, computed on the Dask cluster at ``address``. The
    client reads each scene file and sends the scene (the workers need doorway installed, not
    the files); the rows are the same as local workers' (the scene is the same object)."""
    try:
        from distributed import Client, as_completed
    except ImportError as exc:
        raise DoorwayError(
            f"--scheduler needs Dask's distributed ({exc}); pip install 'doorway[dask]'"
        ) from exc
    try:
        client = Client(address, timeout=DASK_TIMEOUT)
    except (OSError, TimeoutError, ValueError) as exc:
        raise DoorwayError(
            f"cannot reach the Dask scheduler at {address} ({exc}); is it running "
            "(`dask scheduler`, then `dask worker ADDRESS` on each machine)?"
        ) from exc
    try:
        for jobs in passes:
            remote = [(load_scene(j[0]), *j[1:]) for j in jobs]
            futures = client.map(_worker, remote, pure=False)
            for future in as_completed(futures):
                try:
                    row = future.result()
                except Exception as exc:  # a lost connection, a killed worker: not a row's crash
                    raise DoorwayError(
                        f"the Dask cluster at {address} failed during the run "
                        f"({type(exc).__name__}: {exc}); check the scheduler's and the workers' "
                        "logs, then run again"
                    ) from exc
                yield row
    finally:
        client.close()


def _worker_signals() -> None:
    """Workers leave Ctrl-C to the parent, which stops the pool (no traceback per worker), and
    leave on the SIGTERM the pool stops them with by SystemExit, so that their temporary files
    (a compile's build folder) are removed on the way out."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _leave)


def _leave(signum: int, frame: object) -> None:
    raise SystemExit(128 + signum)


def write_csv(rows: list[dict[str, Any]], path: Path, baseline: bool) -> Path:
    cols = list(COLUMNS) + ([f"baseline_{c}" for c in BASELINE_COLUMNS] if baseline else [])
    if any("first_solve_time_s" in r for r in rows):  # --repeat: the first run's times too
        cols += ["first_solve_time_s", "first_build_time_s", "first_declare_time_s"]
    return write_rows(rows, path, cols)


def write_rows(rows: list[dict[str, Any]], path: Path, cols: Iterable[str]) -> Path:
    cols = list(cols)
    with path.open("w", newline="", encoding="utf-8") as fh:
        wr = csv.DictWriter(fh, fieldnames=cols, extrasaction="ignore")
        wr.writeheader()
        for r in rows:
            wr.writerow({c: _csv_value(r.get(c)) for c in cols})
    return path


def _csv_value(v: Any) -> Any:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "" if not math.isfinite(v) else f"{v:.6g}"
    return "" if v is None else v


def _times(rows: list[dict[str, Any]], key: str) -> np.ndarray:
    return np.array([r[key] for r in rows if isinstance(r.get(key), float)], dtype=float)


def _stats(t: np.ndarray) -> str:
    if t.size == 0:
        return "- | - | -"
    p50, p95 = np.percentile(t, [50, 95])
    return f"{1e3 * p50:.0f} | {1e3 * p95:.0f} | {1e3 * t.max():.0f}"


def summary_markdown(result: BenchmarkResult) -> str:
    """Success by door type and drive, time percentiles, and the ratio to the baseline."""
    rows, st = result.rows, result.settings
    lines = [
        f"scenes: {len(rows)} (seed {st.seed}), solver {st.solver}, objective {st.objective}, "
        f"contacts {st.contacts}, wall time {result.wall_time_s:.0f} s"
        + (f", on the Dask cluster at {st.scheduler}" if st.scheduler else "")
        + (
            f"; each scene planned {st.repeat} times in its worker, the last (warm) run "
            "reported (the first's time: first_solve_time_s)"
            if st.repeat > 1
            else ""
        ),
        "",
        "| planner | subset | scenes | converged | verified | time p50 [ms] | time p95 [ms] "
        "| time max [ms] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    subsets: list[tuple[str, Callable[[dict], bool]]] = [
        ("all", lambda r: True),
        ("push", lambda r: r.get("door_type") == "push"),
        ("pull", lambda r: r.get("door_type") == "pull"),
        ("omni", lambda r: r.get("drive") == "omni"),
        ("with obstacles", lambda r: bool(r.get("obstacles"))),
        ("with corridor", lambda r: bool(r.get("corridor"))),
    ]
    planners = [("default", "")] + (
        [(f"baseline ({BASELINE})", "baseline_")] if st.baseline else []
    )
    for label, pre in planners:
        for sub, keep in subsets:
            rs = [r for r in rows if keep(r)]
            if not rs:
                continue
            conv = sum(bool(r.get(f"{pre}solved")) for r in rs)
            ver = sum(bool(r.get(f"{pre}verified")) for r in rs)
            times = _stats(_times(rs, f"{pre}solve_time_s"))
            lines.append(
                f"| {label} | {sub} | {len(rs)} | {conv} ({100 * conv / len(rs):.1f} %) | "
                f"{ver} ({100 * ver / len(rs):.1f} %) | {times} |"
            )
    if st.baseline:
        t, tb = _times(rows, "solve_time_s"), _times(rows, "baseline_solve_time_s")
        if t.size and tb.size:
            lines += [
                "",
                f"median speed-up over the baseline: {np.median(tb) / np.median(t):.1f}x "
                f"(median {1e3 * np.median(tb):.0f} ms vs {1e3 * np.median(t):.0f} ms)",
            ]
    lines += build_lines(rows)
    dur = np.array([r["plan_duration_s"] for r in rows if r.get("verified")], dtype=float)
    lb = np.array([r["duration_lower_bound_s"] for r in rows if r.get("verified")], dtype=float)
    if dur.size:
        ratio = dur / np.maximum(lb, 1e-9)
        lines += [
            "",
            f"plan duration / reference time (path length / v_max + |swing| / omega_door,max): "
            f"median {np.median(ratio):.2f}, min {ratio.min():.2f}, max {ratio.max():.2f}",
        ]
    failed = [r for r in rows if not r.get("verified")]
    if failed:
        lines += ["", "failures (default planner):", ""]
        lines += [f"- {r['scene']}: {r.get('message', '')}" for r in failed]
    return "\n".join(lines) + "\n"


BUILD_PAID_S = 0.2  # [s] a run whose solver builds took longer than this compiled (or loaded)


def build_lines(rows: list[dict[str, Any]]) -> list[str]:
    """How much of the planning time was solver builds (compiles on a cold cache), and which
    runs paid it; the percentiles without it."""
    build = np.array([float(r.get("build_time_s") or 0.0) for r in rows], dtype=float)
    solve = np.array([float(r.get("solve_time_s") or 0.0) for r in rows], dtype=float)
    paid = [r["scene"] for r, b in zip(rows, build, strict=True) if b > BUILD_PAID_S]
    lines = [
        "",
        f"solver builds (declaring a new NLP structure, once per worker; compiling it, once per "
        f"machine, or loading it from the cache, once per worker): {build.sum():.1f} s in all, "
        f"inside the times above; "
        f"{len(paid)} of {len(rows)} runs paid more than {1e3 * BUILD_PAID_S:.0f} ms"
        + (f" ({', '.join(paid[:8])}{', ...' if len(paid) > 8 else ''})" if paid else ""),
    ]
    if build.size and build.sum() > 0:
        net = solve - build
        p50, p95 = np.percentile(net, [50, 95])
        lines.append(
            f"planning time without solver builds: p50 {1e3 * p50:.0f} ms, p95 {1e3 * p95:.0f} ms"
        )
    return lines


def simulation_summary(result: BenchmarkResult, command: str | None = None) -> str:
    """Success of the executed plans by door type, robot and drive, with the machine and the
    command, and the first forbidden contacts of the failed runs by kind."""
    rows, st = result.rows, result.settings
    cmd = command or f"doorway bench --simulate --n {st.n} --seed {st.seed}" + (
        f" --workers {st.workers}" if st.workers else ""
    ) + (f" --contacts {st.contacts}" if st.contacts != "auto" else "") + (
        f" --faults {' '.join(st.faults)}" if st.faults else ""
    ) + (f" --replan {','.join(st.replan)}" if st.replan != ("on",) else "") + (
        f" --latency {st.latency}" if st.latency != "estimated" else ""
    ) + (f" --scheduler {st.scheduler}" if st.scheduler else "")
    first = st.replan[0]  # the tables by robot are of the nominal runs in the first mode
    all_rows, rows = rows, [r for r in rows if r.get("fault", "nominal") == "nominal"
                            and r.get("replan", "off") == first]  # fmt: skip
    lines = [
        f"Command: `{cmd}`. Machine: {machine()}, 1-minute load average "
        f"{os.getloadavg()[0]:.1f} at the end. Wall time {result.wall_time_s:.0f} s. Success: "
        "door past 80 % of its swing, base within 0.15 m of the goal, no forbidden contact "
        "(anything but the gripper on the handle), handle grasped. "
        f"Replanning: {first}"
        + (" (below, by robot and drive)" if len(st.replan) > 1 else "")
        + ".",
        "",
        "| door type | robot | drive | scenes | verified | success | success of verified |",
        "|---|---|---|---|---|---|---|",
    ]

    def line(label: tuple[str, str, str], rs: list[dict[str, Any]]) -> str:
        ver = sum(bool(r.get("verified")) for r in rs)
        ok = sum(bool(r.get("success")) for r in rs)
        rate = f"{100 * ok / ver:.0f} %" if ver else "-"
        return (f"| {' | '.join(label)} | {len(rs)} | {ver} | {ok} ({100 * ok / len(rs):.0f} %) "
                f"| {rate} |")  # fmt: skip

    keys = sorted({(r.get("door_type", "?"), r.get("robot", "?"), r.get("drive", "?"))
                   for r in rows})  # fmt: skip
    for k in keys:
        lines.append(line(k, [r for r in rows if (r.get("door_type"), r.get("robot"),
                                                  r.get("drive")) == k]))  # fmt: skip
    for door in ("push", "pull"):
        rs = [r for r in rows if r.get("door_type") == door]
        if rs:
            lines.append(line((f"**{door}**", "all", "all"), rs))
    lines.append(line(("**all**", "all", "all"), rows))
    if st.faults or len(st.replan) > 1:
        lines += ["", *fault_table(all_rows)]
    replanned = [r for r in all_rows if r.get("replan") == "on" and r.get("replans")]
    if replanned:
        lines += ["", replan_line(replanned)]
    failed = [r for r in rows if r.get("verified") and not r.get("success")]
    kinds: dict[str, int] = {}
    for r in failed:
        kind = r.get("first_contact") or "-"
        if kind == "-":
            kind = "no contact: " + _shortfall(r)
        kinds[f"{r.get('door_type')}: {kind}"] = kinds.get(f"{r.get('door_type')}: {kind}", 0) + 1
    if kinds:
        lines += ["", "Failed runs by first forbidden contact (robot geom / environment geom):", ""]
        lines += [f"- {k}: {n}" for k, n in sorted(kinds.items(), key=lambda kv: -kv[1])]
    unverified = [r for r in rows if not r.get("verified")]
    if unverified:
        lines += ["", "Plans not verified (not executed):", ""]
        lines += [f"- {r['scene']}: {r.get('message', '')}" for r in unverified]
    return "\n".join(lines) + "\n"


def replan_line(rows: list[dict[str, Any]]) -> str:
    """One sentence on the re-solves of the runs that replanned: how many, how many were
    rejected, the spread of the runs' p50 and p95 re-solve times [ms]."""
    n = sum(int(r["replans"]) for r in rows)
    rejected = sum(int(r.get("replans_rejected") or 0) for r in rows)
    p50 = [float(r["replan_solve_ms_p50"]) for r in rows if r.get("replan_solve_ms_p50")]
    p95 = [float(r["replan_solve_ms_p95"]) for r in rows if r.get("replan_solve_ms_p95")]
    return (
        f"Re-solves: {n} in {len(rows)} runs, {rejected} rejected ({100 * rejected / n:.0f} %: "
        "the solver stopped short or the verifier refused the plan; the old plan was kept); "
        f"per run, median re-solve time {np.median(p50):.1f} ms (runs' p50), p95 "
        f"{np.median(p95):.1f} ms (median of the runs' p95), {max(p95):.1f} ms at worst."
    )


def fault_table(rows: list[dict[str, Any]]) -> list[str]:
    """Markdown lines: success per fault group (nominal first) and replanning mode."""
    lines = [
        "Success per fault (the same scenes and plans, but a closer fault's, planned knowing "
        "the door's closer; `replan` on: the rest of the plan re-solved from the measured "
        "state, off: the plan replayed open loop):",
        "",
        "| fault | replan | runs | verified | success | success of verified | slips |",
        "|---|---|---|---|---|---|---|",
    ]
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r.get("fault", "nominal"), r.get("replan", "off")), []).append(r)
    order = sorted(groups, key=lambda k: (k[0] != "nominal", k))
    for fault, replan in order:
        rs = groups[(fault, replan)]
        ver = sum(bool(r.get("verified")) for r in rs)
        ok = sum(bool(r.get("success")) for r in rs)
        slips = sum(int(r.get("slips") or 0) for r in rs)
        rate = f"{100 * ok / ver:.0f} %" if ver else "-"
        lines.append(f"| {fault} | {replan} | {len(rs)} | {ver} | {ok} | {rate} | {slips} |")
    return lines


def plot_faults(rows: list[dict[str, Any]], path: Path) -> Path:
    """Success rate (of verified plans) against each fault's magnitude, one panel a fault; the
    nominal group a dashed line in every panel (not a point: for a slip force or a closing time
    the no-fault value is infinity, not the 0 that stands for it in the settings)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .faults import KINDS

    def rate(rs: list[dict[str, Any]]) -> float:
        ver = [r for r in rs if r.get("verified")]
        return 100.0 * sum(bool(r.get("success")) for r in ver) / len(ver) if ver else math.nan

    nominal = rate([r for r in rows if r.get("fault", "nominal") == "nominal"])
    kinds = sorted({r.get("fault_kind") for r in rows} - {"nominal", None})
    cols = min(4, max(1, len(kinds)))
    n_rows = max(1, math.ceil(len(kinds) / cols))
    fig, axes = plt.subplots(n_rows, cols, figsize=(3.4 * cols, 3.0 * n_rows), squeeze=False)
    flat = [ax for row in axes for ax in row]
    for ax, kind in zip(flat, kinds, strict=False):
        # a group per label: hinge=0.03,0.01 and hinge=0.03,0.035 are two points at 0.03
        groups = sorted({(float(r["fault_level"]), r["fault"]) for r in rows
                         if r.get("fault_kind") == kind})  # fmt: skip
        levels = [v for v, _ in groups]
        ax.axhline(nominal, color="0.5", ls="--", lw=1, label="no fault")
        for mode, style in (("off", "o-"), ("on", "s-")):
            mine = [r for r in rows if r.get("replan", "off") == mode]
            rates = [rate([r for r in mine if r.get("fault") == label]) for _, label in groups]
            if any(r.get("fault_kind") == kind for r in mine):
                ax.plot(levels, rates, style, label="open loop" if mode == "off" else "replan")
        if len(levels) == 1:  # one level: a point in the middle, not at an edge
            ax.set_xlim(levels[0] * 0.5, levels[0] * 1.5 if levels[0] else 1.0)
        ax.set_ylim(-4, 104)  # a point at 0 % stays visible
        ax.set_xlabel(f"{kind} [{KINDS[kind].units[0]}]")
        ax.grid(alpha=0.3)
    for ax in flat[len(kinds) :]:
        ax.set_visible(False)
    for row in axes:
        row[0].set_ylabel("success of verified [%]")
    flat[0].legend(loc="lower left", fontsize=8)
    fig.suptitle("doorway bench --simulate --faults: success against fault magnitude")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def machine() -> str:
    """ "N cores, <CPU model>, Python x.y.z" (the CPU from /proc/cpuinfo on Linux)."""
    import platform

    cpu = platform.processor() or "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{os.cpu_count()} cores, {cpu}, Python {platform.python_version()}"


def _shortfall(r: dict[str, Any]) -> str:
    why = []
    if not r.get("grasped"):
        why.append("never grasped")
    swing = r.get("door_swing_deg") or 0.0
    if (r.get("door_angle_deg") or 0.0) < 0.8 * swing:
        why.append("door short of 80 %")
    if (r.get("goal_error_m") or 0.0) > 0.15:
        why.append("goal missed")
    return ", ".join(why) or "?"


def plot_benchmark(rows: list[dict[str, Any]], path: Path, baseline: bool) -> Path:
    """Planning-time histogram (default vs baseline) and verified success by category."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    t = _times(rows, "solve_time_s")
    series = [("default", t, "tab:blue")]
    if baseline:
        series.append((f"baseline ({BASELINE})", _times(rows, "baseline_solve_time_s"), "tab:red"))
    allt = np.concatenate([s[1] for s in series if s[1].size]) if t.size else np.array([1e-3])
    bins = np.logspace(np.log10(max(allt.min(), 1e-3)), np.log10(allt.max() * 1.01), 40)
    for label, ts, color in series:
        if ts.size:
            ax1.hist(ts, bins=bins, alpha=0.6, label=label, color=color)
    ax1.set_xscale("log")
    ax1.set_xlabel("planning time per scene [s] (solver builds included)")
    ax1.set_ylabel("scenes")
    ax1.yaxis.set_major_locator(MaxNLocator(integer=True))  # counts are whole scenes
    ax1.legend()
    built = sum(float(r.get("build_time_s") or 0.0) for r in rows)
    ax1.set_title(f"{len(rows)} scenes; {built:.1f} s of solver builds (compiles) inside")
    cats = [
        ("push", lambda r: r.get("door_type") == "push"),
        ("pull", lambda r: r.get("door_type") == "pull"),
        ("unicycle", lambda r: r.get("drive") == "unicycle"),
        ("omni", lambda r: r.get("drive") == "omni"),
        ("obstacles", lambda r: bool(r.get("obstacles"))),
        ("corridor", lambda r: bool(r.get("corridor"))),
    ]
    x = np.arange(len(cats))
    width = 0.38
    for i, (label, pre, color) in enumerate(
        [("default", "", "tab:blue")] + ([("baseline", "baseline_", "tab:red")] if baseline else [])
    ):
        rate = []
        for _, keep in cats:
            rs = [r for r in rows if keep(r)]
            rate.append(100.0 * sum(bool(r.get(f"{pre}verified")) for r in rs) / max(len(rs), 1))
        ax2.bar(x + (i - 0.5 * baseline) * width, rate, width, label=label, color=color)
    ax2.set_xticks(x, [c[0] for c in cats])
    ax2.set_ylabel("verified [%]")
    ax2.set_ylim(0, 105)
    ax2.legend(loc="lower right")
    ax2.set_title("success by category")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
