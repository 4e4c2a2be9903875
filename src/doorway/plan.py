"""Plan: the planner's output record and its JSON file format (a public contract)."""

from __future__ import annotations

import json
import math
import reprlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .contacts import Contact, contacts_from_json
from .exceptions import PlanFileError
from .files import read_text

CONTROL_NAMES: dict[str, tuple[str, ...]] = {
    "unicycle": ("v", "omega_base", "omega_door"),
    "omni": ("vx", "vy", "omega_base", "omega_door"),
}
STATE_NAMES = ("x", "y", "theta_base", "theta_door")
STATUSES = ("solved", "failed")
MAX_MAGNITUDE = 1e6  # largest |value| in a plan's arrays [s, m, rad, m/s, rad/s]: beyond, a typo


@dataclass
class Plan:
    """A base path and door-angle trajectory on knots ``t[0..N]`` with piecewise-constant controls.

    States are at the knots (N+1 values each); controls hold over ``[t[k], t[k+1])`` (N values).
    For a unicycle, ``v`` is the forward speed; for an omni base, ``vx``/``vy`` are body-frame.
    Between knots the base follows the exact motion under constant controls (a circular arc).
    """

    scene: str
    status: str  # "solved" or "failed"
    drive: str  # "unicycle" or "omni"
    door_type: str  # "push" or "pull"
    t: np.ndarray  # [s] (N+1,)
    x: np.ndarray  # [m] (N+1,)
    y: np.ndarray  # [m] (N+1,)
    theta_base: np.ndarray  # [rad] (N+1,), unwrapped
    theta_door: np.ndarray  # [rad] (N+1,), absolute panel angle
    controls: dict[str, np.ndarray]  # (N,) each, names from CONTROL_NAMES[drive]
    solve_time_s: float = 0.0  # [s] wall time from parsed scene to plan, verification excluded
    formulation: str = "robust"
    solver: dict[str, Any] = field(default_factory=dict)  # name, return_status, iterations, ...
    verification: dict[str, Any] | None = None
    message: str = ""  # why a failed plan failed
    robot: dict[str, Any] | None = None  # the resolved robot it was planned for (Robot.to_dict)
    contacts: tuple[Contact, ...] = ()  # the contact schedule (doorway.contacts); () in plans
    # written before plans carried one: the door is then held by the start-side handle

    def __post_init__(self) -> None:
        for name in ("t", *STATE_NAMES):
            setattr(self, name, np.asarray(getattr(self, name), dtype=float))
        self.controls = {k: np.asarray(v, dtype=float) for k, v in self.controls.items()}
        n1 = len(self.t)
        for name in STATE_NAMES:
            if len(getattr(self, name)) != n1:
                raise PlanFileError(
                    f"plan '{self.scene}': {name} has {len(getattr(self, name))} "
                    f"values but t has {n1}; states need N+1 values"
                )
        for name, values in self.controls.items():
            if len(values) != n1 - 1:
                raise PlanFileError(
                    f"plan '{self.scene}': controls.{name} has {len(values)} "
                    f"values; expected N = {n1 - 1}"
                )

    @property
    def n_steps(self) -> int:
        return len(self.t) - 1

    @property
    def dt(self) -> np.ndarray:
        return np.diff(self.t)

    @property
    def states(self) -> np.ndarray:
        """(N+1, 4) array of ``[x, y, theta_base, theta_door]``."""
        return np.column_stack([self.x, self.y, self.theta_base, self.theta_door])

    @property
    def body_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """Body-frame (forward, lateral) velocity per interval [m/s]; lateral 0 for a unicycle."""
        if self.drive == "unicycle":
            v = self.controls["v"]
            return v, np.zeros_like(v)
        return self.controls["vx"], self.controls["vy"]

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    def to_json_dict(self) -> dict[str, Any]:
        def arr(a: np.ndarray) -> list[float]:
            return [float(v) for v in a]

        return {
            "scene": self.scene,
            "status": self.status,
            "drive": self.drive,
            "door_type": self.door_type,
            "formulation": self.formulation,
            "message": self.message,
            "t": arr(self.t),
            "x": arr(self.x),
            "y": arr(self.y),
            "theta_base": arr(self.theta_base),
            "theta_door": arr(self.theta_door),
            "controls": {k: arr(v) for k, v in self.controls.items()},
            "solve_time_s": float(self.solve_time_s),
            "solver": _jsonable(self.solver),
            "verification": _jsonable(self.verification),
            **({"robot": _jsonable(self.robot)} if self.robot is not None else {}),
            **({"contacts": [c.to_dict() for c in self.contacts]} if self.contacts else {}),
        }

    @classmethod
    def from_json_dict(cls, data: Any, source: str = "plan") -> Plan:
        if not isinstance(data, dict):
            raise PlanFileError(f"{source}: a plan file must hold a JSON object")

        def need(key: str) -> Any:
            if key not in data:
                raise PlanFileError(f"{source}: key '{key}' is missing; is this a doorway plan?")
            return data[key]

        drive = need("drive")
        if not isinstance(drive, str) or drive not in CONTROL_NAMES:
            raise PlanFileError(
                f"{source}: drive = {reprlib.repr(drive)} must be 'unicycle' or 'omni'"
            )
        arrays = {}
        for key in ("t", *STATE_NAMES):
            arrays[key] = _float_array(need(key), key, source)
        n1 = len(arrays["t"])
        if n1 < 2:
            raise PlanFileError(f"{source}: 't' needs at least 2 knots, got {n1}")
        for key in STATE_NAMES:
            if len(arrays[key]) != n1:
                raise PlanFileError(
                    f"{source}: '{key}' has {len(arrays[key])} values, "
                    f"'t' has {n1}: both must be N+1 long"
                )
        raw_controls = need("controls")
        if not isinstance(raw_controls, dict):
            raise PlanFileError(f"{source}: 'controls' must be an object")
        controls = {}
        for key in CONTROL_NAMES[drive]:
            if key not in raw_controls:
                raise PlanFileError(f"{source}: controls.{key} is missing for drive {drive!r}")
            controls[key] = _float_array(raw_controls[key], f"controls.{key}", source)
            if len(controls[key]) != n1 - 1:
                raise PlanFileError(
                    f"{source}: controls.{key} has {len(controls[key])} values; "
                    f"expected N = {n1 - 1}"
                )
        solve_time = data.get("solve_time_s", 0.0)
        if (
            isinstance(solve_time, bool)
            or not isinstance(solve_time, int | float)
            or not -1e9 < solve_time < 1e9
        ):
            raise PlanFileError(
                f"{source}: solve_time_s = {reprlib.repr(solve_time)} must be a number"
            )
        status = need("status")
        if status not in STATUSES:
            raise PlanFileError(
                f"{source}: status = {reprlib.repr(status)} must be 'solved' or 'failed'"
            )
        solver = data.get("solver") or {}
        if not isinstance(solver, dict):
            raise PlanFileError(f"{source}: solver = {reprlib.repr(solver)} must be an object")
        robot = data.get("robot")
        if robot is not None and not isinstance(robot, dict):
            raise PlanFileError(f"{source}: robot = {reprlib.repr(robot)} must be an object")
        for key in ("scene", "door_type", "formulation", "message"):
            if key in data and not isinstance(data[key], str):
                raise PlanFileError(f"{source}: {key} = {reprlib.repr(data[key])} must be a string")
        contacts = contacts_from_json(data["contacts"], source) if "contacts" in data else ()
        if "contacts" in data and not contacts:
            raise PlanFileError(
                f"{source}: contacts = [] lists no contact; leave the key out for a plan "
                "without a schedule (read as one start-side grasp while the door moves)"
            )
        end = float(arrays["t"][-1])
        for i, c in enumerate(contacts):
            if c.t_start < -1e-9 or c.t_end > end + 1e-6:
                raise PlanFileError(
                    f"{source}: contacts[{i}] runs over [{c.t_start:g}, {c.t_end:g}] s, outside "
                    f"the plan's [0, {end:g}] s"
                )
        return cls(
            robot=robot,
            contacts=contacts,
            scene=str(data.get("scene", "")),
            status=status,
            drive=drive,
            door_type=str(data.get("door_type", "")),
            controls=controls,
            solve_time_s=float(solve_time),
            formulation=str(data.get("formulation", "")),
            solver=dict(solver),
            verification=data.get("verification"),
            message=str(data.get("message", "")),
            **arrays,
        )


def robot_mismatch(plan: Plan, robot: dict[str, Any]) -> str:
    """Why ``plan`` was made for another robot than ``robot`` (a ``Robot.to_dict()``), or "".

    A plan without a ``robot`` record (written before plans carried one) matches any robot.
    """
    if plan.robot is None:
        return ""
    for key in sorted(set(plan.robot) | set(robot)):
        a, b = plan.robot.get(key), robot.get(key)
        if not _same(a, b):
            return (
                f"the plan's robot has {key} = {reprlib.repr(a)}, "
                f"the scene's {key} = {reprlib.repr(b)}"
            )
    return ""


def refuse_other_robot(path: str | Path, plan: Plan, robot: dict[str, Any]) -> None:
    """Raise PlanFileError (exit 2) when ``plan`` carries a robot other than ``robot`` (a
    ``Robot.to_dict()``): the plan read from ``path`` is not this robot's. The drive first: a
    plan written before plans carried their robot has only that."""
    if plan.drive != robot.get("drive"):
        raise PlanFileError(
            f"{path}: the plan is for drive = {plan.drive!r}, but the scene's [robot] drive = "
            f"{robot.get('drive')!r}; is this the plan of another scene?"
        )
    why = robot_mismatch(plan, robot)
    if why:
        raise PlanFileError(
            f"{path}: made for another robot ({why}); plan the scene again with this robot"
        )


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, int | float) and isinstance(b, int | float):
        try:
            return math.isclose(float(a), float(b), rel_tol=1e-9, abs_tol=1e-9)
        except OverflowError:  # an integer beyond any float (a mangled file) equals no number
            return a == b
    return a == b


def _float_array(value: Any, key: str, source: str) -> np.ndarray:
    if not isinstance(value, list):
        raise PlanFileError(f"{source}: '{key}' must be a list of numbers")
    for i, v in enumerate(value):
        if not isinstance(v, int | float) or isinstance(v, bool):
            raise PlanFileError(
                f"{source}: '{key}' must be a list of numbers; {key}[{i}] = {reprlib.repr(v)}"
            )
    try:
        a = np.asarray(value, dtype=float)
    except OverflowError:  # an integer beyond a float's range
        a = np.full(len(value), np.inf)
    if not np.all(np.isfinite(a)):
        raise PlanFileError(f"{source}: '{key}' holds non-finite values")
    if np.any(np.abs(a) > MAX_MAGNITUDE):
        i = int(np.argmax(np.abs(a) > MAX_MAGNITUDE))
        raise PlanFileError(
            f"{source}: {key}[{i}] = {a[i]:g} is beyond {MAX_MAGNITUDE:g}; no doorway plan holds "
            "such a number (a damaged file?)"
        )
    return a


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return [_jsonable(x) for x in v.tolist()]
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def save_plan(plan: Plan, path: str | Path) -> None:
    Path(path).write_text(json.dumps(plan.to_json_dict(), indent=1) + "\n", encoding="utf-8")


def _unique_keys(pairs: list[tuple[str, Any]], path: Path) -> dict[str, Any]:
    """A JSON object, refusing a key given twice (which of the two would count?)."""
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise PlanFileError(f"{path}: invalid JSON: key '{key}' is given twice")
        out[key] = value
    return out


def load_plan(path: str | Path) -> Plan:
    path = Path(path)
    text = read_text(path, "plan file", PlanFileError)
    try:
        data = json.loads(text, object_pairs_hook=lambda pairs: _unique_keys(pairs, path))
    except json.JSONDecodeError as exc:
        raise PlanFileError(f"{path}: invalid JSON: {exc}") from exc
    except ValueError as exc:  # an integer of more than 4300 digits
        raise PlanFileError(f"{path}: invalid JSON: a number is too long") from exc
    except RecursionError:
        raise PlanFileError(f"{path}: invalid JSON: arrays or objects nested too deep") from None
    return Plan.from_json_dict(data, source=str(path))
