"""Replay: one time line of a plan or a simulated run, the input of every exporter and viewer.

A :class:`Replay` holds samples of the base pose, the six arm joints, the door angle and whether
the gripper holds the handle, plus the planned base path (the plan's knots) and the contact
schedule: the intervals in which the plan has the gripper on the handle and, for a simulated run,
the grasps and the forbidden contacts that the simulator saw.

From a plan (:func:`replay_from_plan`) the arm stays in the ``READY`` posture (a plan holds no arm
joints) and the grasp is the planned door-moving interval. From a simulation,
:class:`SimRecorder` is the ``callback`` of :func:`doorway.simulation.simulate` and records the
simulator's own state at every control period.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..contacts import Contact
from ..exceptions import DoorwayError
from ..kinematics import door_moving, moving_runs
from ..manipulator import READY
from ..plan import Plan
from ..reference import Reference

REPLAY_FILE = "replay.json"


@dataclass
class Replay:
    """Samples at times ``t`` and the schedule of contacts (see the module docstring)."""

    source: str  # "plan" or "simulation"
    t: np.ndarray  # [s] (K,)
    base: np.ndarray  # (K, 3) x [m], y [m], heading [rad]
    arm: np.ndarray  # (K, 6) arm joint angles [rad], doorway.manipulator.ARM_JOINTS order
    door: np.ndarray  # (K,) absolute panel angle [rad]
    grasped: np.ndarray  # (K,) bool: the gripper holds the handle
    plan_path: np.ndarray  # (N+1, 4) t [s], x [m], y [m], heading [rad]: the plan's knots
    plan_door: np.ndarray  # (N+1,) planned absolute door angle [rad]
    contacts: dict[str, list[dict[str, Any]]] = field(default_factory=dict)
    metrics: dict[str, Any] = field(default_factory=dict)
    scene_file: str = ""  # the scene's path, when known

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, float)
        self.base = np.asarray(self.base, float).reshape(-1, 3)
        self.arm = np.asarray(self.arm, float).reshape(-1, 6)
        self.door = np.asarray(self.door, float)
        self.grasped = np.asarray(self.grasped, bool)
        self.plan_path = np.asarray(self.plan_path, float).reshape(-1, 4)
        self.plan_door = np.asarray(self.plan_door, float)
        k = len(self.t)
        for name in ("base", "arm", "door", "grasped"):
            if len(getattr(self, name)) != k:
                raise DoorwayError(f"replay: {name} has {len(getattr(self, name))} samples, t {k}")

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0

    def index_at(self, time_s: float) -> int:
        """The last sample at or before ``time_s``."""
        return int(np.clip(np.searchsorted(self.t, time_s, side="right") - 1, 0, len(self.t) - 1))

    def to_json_dict(self) -> dict[str, Any]:
        def arr(a: np.ndarray) -> list:
            return np.round(a, 6).tolist()

        return {
            "source": self.source,
            "scene_file": self.scene_file,
            "t": arr(self.t),
            "base": arr(self.base),
            "arm": arr(self.arm),
            "door": arr(self.door),
            "grasped": self.grasped.astype(int).tolist(),
            "plan_path": arr(self.plan_path),
            "plan_door": arr(self.plan_door),
            "contacts": self.contacts,
            "metrics": self.metrics,
        }

    @classmethod
    def from_json_dict(cls, data: dict[str, Any]) -> Replay:
        try:
            return cls(**{k: data[k] for k in _FIELDS})
        except (KeyError, TypeError, ValueError) as exc:
            raise DoorwayError(f"replay file: {exc}; was it written by doorway simulate?") from exc


_FIELDS = ("source", "scene_file", "t", "base", "arm", "door", "grasped", "plan_path")
_FIELDS += ("plan_door", "contacts", "metrics")


def save_replay(replay: Replay, path: str | Path) -> Path:
    path = Path(path)
    path.write_text(json.dumps(replay.to_json_dict()) + "\n", encoding="utf-8")
    return path


def load_replay(path: str | Path) -> Replay:
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DoorwayError(f"{path} does not exist; run doorway simulate -o DIR first") from None
    except json.JSONDecodeError as exc:
        raise DoorwayError(f"{path}: invalid JSON: {exc}") from exc
    return Replay.from_json_dict(data)


def planned_contacts(plan: Plan) -> list[dict[str, Any]]:
    """The plan's contact schedule as replay records ``{"kind", "start_s", "end_s", "source"}``
    (with ``face`` and ``distance`` when the plan has a ``contacts`` schedule).

    A plan without one grasps the handle while it moves the door (``|omega_door| > 0``); each
    maximal run of such intervals is then one ``grasp``.
    """
    if plan.contacts:
        return [jsonable(_contact_record(c)) for c in plan.contacts]
    return [
        {
            "kind": "grasp",
            "start_s": round(float(plan.t[a]), 4),
            "end_s": round(float(plan.t[b]), 4),
            "source": "plan",
        }
        for a, b in moving_runs(door_moving(plan))
    ]


def _contact_record(c: Contact) -> dict[str, Any]:
    return {
        "kind": c.mode,
        "start_s": round(c.t_start, 4),
        "end_s": round(c.t_end, 4),
        "face": c.face,
        "distance": c.distance,
        "source": "plan",
    }


def jsonable(v: Any) -> Any:
    """``v`` with numpy values as Python ones and non-finite floats as None (strict JSON)."""
    if isinstance(v, dict):
        return {str(k): jsonable(x) for k, x in v.items()}
    if isinstance(v, list | tuple | np.ndarray):
        return [jsonable(x) for x in v]
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def intervals(t: np.ndarray, flag: np.ndarray, kind: str, source: str) -> list[dict[str, Any]]:
    """Maximal runs of ``flag`` as ``{"kind", "start_s", "end_s", "source"}``."""
    out = []
    on = None
    for k, f in enumerate(flag):
        if f and on is None:
            on = k
        if on is not None and (not f or k == len(flag) - 1):
            end = k if f else k - 1
            out.append(
                {
                    "kind": kind,
                    "start_s": round(float(t[on]), 4),
                    "end_s": round(float(t[end]), 4),
                    "source": source,
                }
            )
            on = None
    return out


def replay_from_plan(plan: Plan, rate_hz: float = 20.0) -> Replay:
    """Samples of the plan at ``rate_hz`` [Hz] (the exact arcs between knots), arm at READY."""
    if not 1.0 <= rate_hz <= 1000.0:
        raise DoorwayError(f"replay rate {rate_hz:g} Hz must be in [1, 1000]")
    ref = Reference(plan)
    t0, t1 = float(plan.t[0]), float(plan.t[-1])
    # (less a rounding allowance: a 24 s plan of 50 steps of 0.48 s ends at 24.000000000000018 s,
    # which must give the same 20 Hz grid as 24 s, not one sample more and every sample shifted)
    n = max(2, math.ceil((t1 - t0) * rate_hz - 1e-6) + 1)
    t = np.linspace(t0, t1, n)
    on = ref.at_times(t)
    base = np.column_stack([on.x, on.y, on.theta])
    door = on.door
    schedule = planned_contacts(plan)
    grasped = np.zeros(n, bool)
    for c in schedule:
        if c.get("kind", "grasp") == "grasp":
            grasped |= (t >= c["start_s"]) & (t <= c["end_s"])
    return Replay(
        source="plan",
        t=t,
        base=base,
        arm=np.tile(np.array(READY), (n, 1)),
        door=door,
        grasped=grasped,
        plan_path=np.column_stack([plan.t, plan.x, plan.y, plan.theta_base]),
        plan_door=plan.theta_door,
        contacts={"planned": schedule},
        metrics={"status": plan.status, "verification": plan.verification or {}},
    )


class SimRecorder:
    """``callback(t, world)`` for :func:`doorway.simulation.simulate`: records the simulator.

    Besides the replay's samples it keeps the simulator's world poses of ``probe_bodies``
    (MuJoCo body names) for checks of the exported frames.
    """

    def __init__(self, probe_bodies: tuple[str, ...] = ("gripper", "door")) -> None:
        self.t: list[float] = []
        self.base: list[np.ndarray] = []
        self.arm: list[np.ndarray] = []
        self.door: list[float] = []
        self.grasped: list[bool] = []
        self.probe_bodies = probe_bodies
        self.probes: dict[str, list[np.ndarray]] = {b: [] for b in probe_bodies}

    def __call__(self, t: float, world: Any) -> None:
        self.t.append(float(t))
        self.base.append(world.base_pose())
        self.arm.append(world.arm_q())
        self.door.append(world.door_angle())
        self.grasped.append(bool(world.grasped))
        d = world.data
        for name in self.probe_bodies:
            b = world.model.body(name).id
            T = np.eye(4)
            T[:3, :3] = d.xmat[b].reshape(3, 3)
            T[:3, 3] = d.xpos[b]
            self.probes[name].append(T)

    def replay(self, plan: Plan, metrics: dict[str, Any], scene_file: str = "") -> Replay:
        """The recorded run with the plan's schedule and the contacts the simulator saw."""
        if not self.t:
            raise DoorwayError("the simulation recorded no samples")
        t = np.asarray(self.t)
        grasped = np.asarray(self.grasped)
        executed = intervals(t, grasped, "grasp", "simulation")
        executed += [  # the supervisor's push phases (no grasp flag: the hand only touches)
            {"kind": "push", "start_s": t0, "end_s": t1, "source": "simulation"}
            for t0, t1 in metrics.get("push_windows_s", [])
        ]
        executed.sort(key=lambda c: c["start_s"])
        forbidden = [
            {
                "kind": "collision",
                "start_s": e["t_s"],
                "end_s": round(e["t_s"] + e["duration_s"], 4),
                "robot": e["robot"],
                "environment": e["environment"],
                "penetration_m": e["penetration_m"],
                "source": "simulation",
            }
            for e in metrics.get("collision_events", [])
        ]
        return Replay(
            source="simulation",
            t=t,
            base=np.asarray(self.base),
            arm=np.asarray(self.arm),
            door=np.asarray(self.door),
            grasped=grasped,
            plan_path=np.column_stack([plan.t, plan.x, plan.y, plan.theta_base]),
            plan_door=plan.theta_door,
            contacts={
                "planned": planned_contacts(plan),
                "executed": executed,
                "forbidden": forbidden,
            },
            metrics=jsonable(metrics),
            scene_file=scene_file,
        )
