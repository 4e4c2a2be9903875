"""Scene: the robot, the door in its wall, obstacles, start and goal, read from a TOML file.

The TOML schema is a public contract (see README). Every key is validated before any solving;
a bad key raises :class:`SceneError` naming the key and the value.
"""

from __future__ import annotations

import difflib
import math
import reprlib
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Any

from .exceptions import SceneError
from .files import read_text
from .footprint import CoverDiscs, Footprint, FootprintError
from .planning.formulation import FORMULATIONS as _FORMULATIONS

Point = tuple[float, float]

DRIVES = ("unicycle", "omni")
FORMULATIONS = tuple(_FORMULATIONS)
SOLVERS = ("auto", "ipopt", "fatrop")  # auto: Fatrop first, IPOPT as the fallback
OBJECTIVES = ("effort", "time")
CONTACT_PLANS = ("auto", "grasp", "switch")  # [planner] contacts: which contact schedules the
# planner tries on a pull door (one grasp, then a switch; one grasp only; a switch only)
MAX_STEPS = 5000  # [-] largest horizon N accepted
DEFAULT_STEPS = 50  # [-] horizon N when [planner] steps is not given (see docs/formulation.md)
DEFAULT_HANDLE_HEIGHT = 0.95  # [m] lever height; ADA 2010 sec. 404.2.7 allows 0.865-1.22 m
HANDLE_HEIGHT_RANGE = (0.865, 1.22)  # [m] ADA 2010 sec. 404.2.7 operable parts
DEFAULT_HANDLE_OFFSET = 0.09  # [m] a lever's grip axis off the panel's mid-plane
DEFAULT_DOOR_THICKNESS = 0.04  # [m] between interior (1-3/8 in) and commercial (1-3/4 in) leaves
DOOR_THICKNESS_RANGE = (0.01, 0.1)  # [m]
DEFAULT_DOOR_MASS = 20.0  # [kg] a solid-core interior leaf (hollow-core: ~10 kg, fire doors ~40-60)
DEFAULT_DOOR_DAMPING = 2.0  # [N m s/rad] hinge viscous damping
DEFAULT_DOOR_FRICTION = 1.0  # [N m] hinge dry friction (MuJoCo frictionloss)
MAX_DOOR_MASS = 500.0  # [kg]
MAX_DOOR_TORQUE = 500.0  # [N m] largest damping [N m s/rad], friction [N m] and closer [N m/rad]
HANDLES = ("both", "start_side")  # [door] handles: a handle on each face, or on the start side
# only (a door whose far side has a push plate or nothing: that side can only be pushed)
DEFAULT_WALL_THICKNESS = 0.10  # [m] a stud wall with its boards (2x4 studs: 3.5 in + 2 x 1/2 in)
MAX_WALL_THICKNESS = 0.5  # [m]
MAX_ITERATIONS = 10000  # [-] largest [planner] max_iterations accepted (IPOPT's default: 3000)
MAX_OBSTACLES = 20  # [-] most [[obstacles]] accepted (each count is its own compiled NLP)
MAX_FOOTPRINT_VERTICES = 16  # [-] most corners of a [robot] footprint (each corner is rows at
# every knot with a [bounds] box: a 200-corner "circle" took 80 s to compile)
MIN_RATE = 1e-3  # [-] least max_speed [m/s], max_turn_rate and max_door_rate [rad/s]: below,
# a plan needs more than days (1e-300 m/s printed a 300-digit "at least ... s")
MIN_WALL_EXTENT = 0.05  # [m] least [wall] extent beside the doorway (a wall of 1e-20 m left
# the planner's geometry degenerate)
MAX_LENGTH = 1000.0  # [m] largest |number| of a length or coordinate (1 km)
# largest |value| of the keys that are not lengths: beyond these a number is a typo or a unit
# mix-up (m/s vs mm/s, deg vs rad), and the solvers stall or overflow on it
PHYSICAL_LIMITS: dict[str, tuple[float, str]] = {
    "max_speed": (10.0, "m/s"),
    "max_turn_rate": (20.0, "rad/s"),
    "max_door_rate": (20.0, "rad/s"),
    "closed_angle_deg": (3600.0, "deg"),
    "duration": (3600.0, "s"),
    "mass": (MAX_DOOR_MASS, "kg"),
    "damping": (MAX_DOOR_TORQUE, "N m s/rad"),
    "friction": (MAX_DOOR_TORQUE, "N m"),
    "closer_stiffness": (MAX_DOOR_TORQUE, "N m/rad"),
}
MAX_HEADING_DEG = 3600.0  # [deg] largest |heading| of [start] and [goal] pose


@dataclass(frozen=True)
class Robot:
    """Planar model of the mobile manipulator (paper Sec. 2.1)."""

    drive: str  # "unicycle" (v, omega) or "omni" (body-frame vx, vy, omega)
    radius: float | None  # [m] base collision circle R_base (None: a footprint polygon)
    safety_margin: float  # [m] d_s, added to R_base in the planner's clearance constraint
    reach: tuple[float, float]  # [m] (r_min, r_max) arm-mount-to-handle distances for a grasp
    max_speed: float  # [m/s] |v| (unicycle) or |(vx, vy)| (omni)
    max_turn_rate: float  # [rad/s] |omega_base|
    max_door_rate: float  # [rad/s] |omega_door|
    footprint: tuple[Point, ...] | None = None  # [m] convex polygon, base frame, CCW
    arm_mount: Point = (0.0, 0.0)  # [m] the arm's base axis in the base frame
    arm_radius: float = 0.0  # [m] the arm's link radius in the planar arm model (0: no model)
    preset: str | None = None  # the robot preset this robot came from (see doorway.robots)

    @property
    def r_min(self) -> float:
        return self.reach[0]

    @property
    def r_max(self) -> float:
        return self.reach[1]

    @cached_property
    def shape(self) -> Footprint:
        """The base's outline: a disc of ``radius`` or the ``footprint`` polygon."""
        if self.footprint is not None:
            return Footprint.polygon(self.footprint)
        assert self.radius is not None
        return Footprint.disc(self.radius)

    @cached_property
    def cover(self) -> CoverDiscs:
        """The planner's covering discs of the footprint. A unicycle's lie along its x axis, the
        only way it moves, so that its y extent, the width it needs through a doorway, stays
        tight; an omni base's along the footprint's long axis (doorway.footprint)."""
        if self.drive == "unicycle":
            return self.shape.covering_discs(axis=(1.0, 0.0))
        return self.shape.cover

    @property
    def passing_width(self) -> float:
        """The least doorway the outline needs [m] (:meth:`Footprint.passing_width`)."""
        return self.shape.passing_width(self.drive)

    @property
    def clearance_radius(self) -> float:
        """Radius of each of the planner's covering discs plus the safety margin [m]."""
        return self.cover.radius + self.safety_margin

    def to_dict(self) -> dict[str, Any]:
        """The resolved robot, as the plan file and ``[robot]`` keys carry it."""
        out: dict[str, Any] = {"drive": self.drive}
        if self.footprint is not None:
            out["footprint"] = [list(v) for v in self.footprint]
        else:
            out["radius"] = self.radius
        out.update(
            safety_margin=self.safety_margin,
            reach=list(self.reach),
            max_speed=self.max_speed,
            max_turn_rate=self.max_turn_rate,
            max_door_rate=self.max_door_rate,
            arm_mount=list(self.arm_mount),
            arm_radius=self.arm_radius,
        )
        return out


@dataclass(frozen=True)
class Door:
    """A hinged door panel; angles are absolute, world frame, counter-clockwise positive."""

    hinge: Point  # [m] world frame
    closed_angle: float  # [rad] hinge -> free edge when closed; the wall lies on this line
    swing: float  # [rad] signed rotation from closed to fully open
    width: float  # [m] panel length = clear doorway width
    handle_distance: float  # [m] hinge to handle along the panel
    handle_height: float = DEFAULT_HANDLE_HEIGHT  # [m] above the floor (simulator, presets)
    handle_offset: float = DEFAULT_HANDLE_OFFSET  # [m] grip point off the panel's mid-plane
    thickness: float = DEFAULT_DOOR_THICKNESS  # [m] the panel's thickness (a slab about its line)
    handles: str = "both"  # which faces have a handle: "both" or "start_side" (see HANDLES)
    # the panel's physics (the simulator's; the planner's door is the paper's integrator)
    mass: float = DEFAULT_DOOR_MASS  # [kg]
    damping: float = DEFAULT_DOOR_DAMPING  # [N m s/rad] hinge viscous damping
    friction: float = DEFAULT_DOOR_FRICTION  # [N m] hinge dry friction
    closer_stiffness: float = 0.0  # [N m/rad] a closer spring towards closed; 0: none

    @property
    def physics(self) -> dict[str, float]:
        """The [door] physics keys and their values (SI units)."""
        return {
            "mass": self.mass,
            "damping": self.damping,
            "friction": self.friction,
            "closer_stiffness": self.closer_stiffness,
        }

    def has_handle(self, face: str) -> bool:
        """Whether ``face`` ("start_side" or "goal_side") has a handle that can be grasped."""
        return self.handles == "both" or face == "start_side"

    @property
    def handle_faces(self) -> tuple[str, ...]:
        """The faces with a handle bar, the start side first."""
        return tuple(f for f in ("start_side", "goal_side") if self.has_handle(f))

    @property
    def open_angle(self) -> float:
        """Absolute panel angle when fully open [rad]."""
        return self.closed_angle + self.swing

    @property
    def angle_range(self) -> tuple[float, float]:
        """(lower, upper) absolute panel angle over the swing [rad]."""
        return (min(self.closed_angle, self.open_angle), max(self.closed_angle, self.open_angle))

    def direction(self, angle: float) -> Point:
        return (math.cos(angle), math.sin(angle))

    @property
    def normal(self) -> Point:
        """Unit normal of the wall, the closed direction turned by +90 degrees."""
        c, s = self.direction(self.closed_angle)
        return (-s, c)

    def handle(self, angle: float) -> Point:
        """Handle position for panel angle ``angle`` (paper eq. 3) [m]."""
        c, s = self.direction(angle)
        return (self.hinge[0] + self.handle_distance * c, self.hinge[1] + self.handle_distance * s)

    def free_edge(self, angle: float) -> Point:
        c, s = self.direction(angle)
        return (self.hinge[0] + self.width * c, self.hinge[1] + self.width * s)


@dataclass(frozen=True)
class Obstacle:
    center: Point  # [m]
    radius: float  # [m]


@dataclass(frozen=True)
class Pose:
    x: float  # [m]
    y: float  # [m]
    heading: float  # [rad]


@dataclass(frozen=True)
class PlannerSettings:
    duration: float = 20.0  # [s] horizon length T
    steps: int = DEFAULT_STEPS  # horizon steps N
    formulation: str = "robust"  # "robust" (default) or "paper" (faithful baseline)
    solver: str = "auto"  # "auto" (Fatrop, then IPOPT fallbacks), "ipopt" or "fatrop"
    max_iterations: int = 3000  # IPOPT iterations
    objective: str = "effort"  # "effort" (fixed duration T) or "time" (as fast as allowed, <= T)
    contacts: str = "auto"  # pull doors: "auto" (one grasp, else a switch), "grasp", "switch"

    @property
    def dt(self) -> float:
        return self.duration / self.steps


@dataclass(frozen=True)
class Scene:
    robot: Robot
    door: Door
    start: Pose
    goal: Pose
    wall_extent: float = 5.0  # [m] wall length beyond each side of the doorway
    wall_thickness: float = DEFAULT_WALL_THICKNESS  # [m] the wall is a slab about its line
    bounds: tuple[tuple[float, float], tuple[float, float]] | None = None  # [m] ((x), (y))
    obstacles: tuple[Obstacle, ...] = ()
    planner: PlannerSettings = field(default_factory=PlannerSettings)
    name: str = "scene"

    # ---- derived geometry -------------------------------------------------------------------
    def side_of_wall(self, p: Point) -> float:
        """Signed distance of ``p`` from the wall line, positive on the normal's side [m]."""
        nx, ny = self.door.normal
        return (p[0] - self.door.hinge[0]) * nx + (p[1] - self.door.hinge[1]) * ny

    @property
    def start_side(self) -> int:
        return 1 if self.side_of_wall((self.start.x, self.start.y)) > 0 else -1

    @property
    def door_type(self) -> str:
        """ "push" when the panel sweeps away from the start side, "pull" when toward it."""
        swept_side = 1 if self.door.swing > 0 else -1
        return "pull" if swept_side == self.start_side else "push"

    @property
    def wall_segments(self) -> tuple[tuple[Point, Point], tuple[Point, Point]]:
        """The two wall segments on either side of the doorway."""
        hx, hy = self.door.hinge
        ex, ey = self.door.direction(self.door.closed_angle)
        w, ext = self.door.width, self.wall_extent
        left = ((hx - ext * ex, hy - ext * ey), (hx, hy))
        right = ((hx + w * ex, hy + w * ey), (hx + (w + ext) * ex, hy + (w + ext) * ey))
        return (left, right)

    def transformed(self, rotation: float, translation: Point) -> Scene:
        """This scene rotated by ``rotation`` [rad] about the origin, then translated [m].

        Bounds are dropped (an axis-aligned box does not rotate into a box).
        """
        c, s = math.cos(rotation), math.sin(rotation)

        def tp(p: Point) -> Point:
            return (c * p[0] - s * p[1] + translation[0], s * p[0] + c * p[1] + translation[1])

        def tpose(q: Pose) -> Pose:
            x, y = tp((q.x, q.y))
            return Pose(x, y, q.heading + rotation)

        door = replace(
            self.door, hinge=tp(self.door.hinge), closed_angle=self.door.closed_angle + rotation
        )
        obstacles = tuple(Obstacle(tp(o.center), o.radius) for o in self.obstacles)
        return replace(
            self,
            door=door,
            start=tpose(self.start),
            goal=tpose(self.goal),
            obstacles=obstacles,
            bounds=None,
        )

    def to_toml_dict(self) -> dict[str, Any]:
        """The scene as the TOML schema's nested dict (degrees for angles)."""
        r, d = self.robot, self.door
        out: dict[str, Any] = {
            "name": self.name,
            "robot": r.to_dict() | ({"preset": r.preset} if r.preset else {}),
            "door": {
                "hinge": list(d.hinge),
                "closed_angle_deg": math.degrees(d.closed_angle),
                "open_angle_deg": math.degrees(d.swing),
                "width": d.width,
                "handle_distance": d.handle_distance,
                "handle_height": d.handle_height,
                "handle_offset": d.handle_offset,
                "thickness": d.thickness,
                "handles": d.handles,
            }
            | {k: v for k, v in d.physics.items() if v != getattr(Door, k)},
            "wall": {"extent": self.wall_extent, "thickness": self.wall_thickness},
            "start": {"pose": [self.start.x, self.start.y, math.degrees(self.start.heading)]},
            "goal": {"pose": [self.goal.x, self.goal.y, math.degrees(self.goal.heading)]},
            "planner": {
                "duration": self.planner.duration,
                "steps": self.planner.steps,
                "formulation": self.planner.formulation,
                "solver": self.planner.solver,
                "max_iterations": self.planner.max_iterations,
                "objective": self.planner.objective,
                "contacts": self.planner.contacts,
            },
        }
        if self.bounds is not None:
            out["bounds"] = {"x": list(self.bounds[0]), "y": list(self.bounds[1])}
        if self.obstacles:
            out["obstacles"] = [
                {"center": list(o.center), "radius": o.radius} for o in self.obstacles
            ]
        return out


# ---- reading and validation ----------------------------------------------------------------

_MISSING = object()

_SCHEMA: dict[str, tuple[str, ...]] = {
    "": ("name", "robot", "door", "wall", "start", "goal", "bounds", "obstacles", "planner"),
    "robot": (
        "preset",
        "drive",
        "radius",
        "footprint",
        "arm_mount",
        "arm_radius",
        "safety_margin",
        "reach",
        "max_speed",
        "max_turn_rate",
        "max_door_rate",
    ),
    "door": (
        "hinge",
        "closed_angle_deg",
        "open_angle_deg",
        "width",
        "handle_distance",
        "handle_height",
        "handle_offset",
        "thickness",
        "handles",
        "mass",
        "damping",
        "friction",
        "closer_stiffness",
    ),
    "wall": ("extent", "thickness"),
    "start": ("pose",),
    "goal": ("pose",),
    "bounds": ("x", "y"),
    "obstacles": ("center", "radius"),
    "planner": (
        "duration",
        "steps",
        "formulation",
        "solver",
        "max_iterations",
        "objective",
        "contacts",
    ),
}


class _Table:
    """A TOML table with typed, named getters that raise :class:`SceneError` on bad input."""

    def __init__(self, data: Any, section: str, source: str) -> None:
        self.section = section
        self.source = source
        label = f"[{section}]" if section else "the top level"
        if not isinstance(data, Mapping):
            self.fail(None, data, f"{label} must be a table")
        self.data = data
        schema_key = section.split("[")[0].strip("[]")
        known = _SCHEMA.get(schema_key, ())
        for key in data:
            if key not in known:
                hint = difflib.get_close_matches(key, known, n=1)
                value = data[key]
                if not section and (
                    isinstance(value, Mapping)
                    or (isinstance(value, list) and value and isinstance(value[0], Mapping))
                ):
                    extra = (
                        f"; did you mean [{hint[0]}]?"
                        if hint
                        else f"; known sections: {', '.join(known)}"
                    )
                    raise SceneError(f"{source}: [{key}] is not a known section{extra}")
                extra = (
                    f"; did you mean '{hint[0]}'?" if hint else f"; known keys: {', '.join(known)}"
                )
                self.fail(key, value, "is not a known key" + extra)

    def where(self, key: str | None) -> str:
        if key is None:
            return f"[{self.section}]" if self.section else "scene"
        return f"[{self.section}] {key}" if self.section else key

    def fail(self, key: str | None, value: Any, why: str) -> None:
        shown = "" if value is _MISSING else f" = {_SHORT.repr(value)}"
        raise SceneError(f"{self.source}: {self.where(key)}{shown} {why}")

    def raw(self, key: str, default: Any = _MISSING) -> Any:
        if key in self.data:
            return self.data[key]
        if default is _MISSING:
            self.fail(key, _MISSING, "is missing (required)")
        return default

    def number(
        self,
        key: str,
        default: Any = _MISSING,
        *,
        low: float | None = None,
        low_open: bool = False,
        high: float | None = None,
        unit: str = "",
    ) -> float:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.fail(key, value, f"must be a number{unit and ' [' + unit + ']'}")
        as_float = _as_float(value)
        if not math.isfinite(as_float):
            why = (
                "must be finite"
                if isinstance(value, float)
                else ("is larger than any physical value; is it a typo or in other units?")
            )  # an integer of hundreds of digits is no float: quote it, not "inf"
            self.fail(key, value, why)
        value = as_float
        self.physical(key, [value])
        if low is not None and (value <= low if low_open else value < low):
            self.fail(
                key, value, f"must be {'>' if low_open else '>='} {low:g}{unit and ' ' + unit}"
            )
        if high is not None and value > high:
            self.fail(key, value, f"must be <= {high:g}{unit and ' ' + unit}")
        return value

    def integer(
        self, key: str, default: Any = _MISSING, *, low: int, high: int | None = None
    ) -> int:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(key, value, "must be an integer")
        if value < low:
            self.fail(key, value, f"must be >= {low}")
        if high is not None and value > high:
            self.fail(key, value, f"must be <= {high}")
        return int(value)

    def vector(self, key: str, length: int, default: Any = _MISSING, unit: str = "") -> list[float]:
        value = self.raw(key, default)
        ok = (
            isinstance(value, list)
            and len(value) == length
            and all(
                isinstance(v, int | float)
                and not isinstance(v, bool)
                and math.isfinite(_as_float(v))
                for v in value
            )
        )
        if not ok:
            self.fail(
                key, value, f"must be a list of {length} finite numbers{unit and ' [' + unit + ']'}"
            )
        self.physical(key, [float(v) for v in value])
        return [float(v) for v in value]

    def physical(self, key: str, values: list[float]) -> None:
        """Refuse a number beyond the physical range of ``key`` (see :data:`PHYSICAL_LIMITS`)."""
        for i, v in enumerate(values):
            limit, unit = PHYSICAL_LIMITS.get(key, (MAX_LENGTH, "m"))
            if key == "pose" and i == 2:
                limit, unit = MAX_HEADING_DEG, "deg"
            if abs(v) > limit:
                what = f"has {key}[{i}] = {v:g}" if len(values) > 1 else "is"
                self.fail(
                    key,
                    values if len(values) > 1 else v,
                    f"{what} outside the physical range (at most {limit:g} {unit} in magnitude); "
                    "is it a typo or in other units?",
                )

    def choice(self, key: str, options: tuple[str, ...], default: Any = _MISSING) -> str:
        value = self.raw(key, default)
        if value not in options:
            self.fail(key, value, f"must be one of {', '.join(repr(o) for o in options)}")
        return str(value)

    def table(self, key: str, default: Any = _MISSING) -> _Table:
        if key not in self.data and default is _MISSING:
            raise SceneError(f"{self.source}: the [{key}] section is missing (required)")
        return _Table(self.raw(key, default), key, self.source)


_SHORT = reprlib.Repr()  # values shown in messages: long lists, numbers and strings cut short
_SHORT.maxlevel, _SHORT.maxlist, _SHORT.maxlong, _SHORT.maxstring = 3, 8, 24, 60


def _as_float(value: int | float) -> float:
    """``value`` as a float; an integer too large for one is infinite (not an OverflowError)."""
    try:
        return float(value)
    except OverflowError:
        return math.inf


def load_scene(path: str | Path) -> Scene:
    """Read and validate a scene TOML file."""
    path = Path(path)
    text = read_text(path, "scene file", SceneError)
    try:
        data = tomllib.loads(text)
    except ValueError as exc:  # TOMLDecodeError, or an integer of more than 4300 digits
        why = str(exc) if isinstance(exc, tomllib.TOMLDecodeError) else "a number is too long"
        raise SceneError(f"{path}: invalid TOML: {why}") from exc
    except RecursionError:
        raise SceneError(f"{path}: invalid TOML: arrays or tables nested too deep") from None
    return parse_scene(data, source=str(path), default_name=path.stem)


def parse_scene(
    data: Mapping[str, Any], source: str = "scene", default_name: str = "scene"
) -> Scene:
    """Validate a scene given as the TOML schema's nested dict."""
    top = _Table(data, "", source)
    name = top.raw("name", default_name)
    if not isinstance(name, str) or not name.strip():
        top.fail("name", name, "must be a non-empty string")

    rt = top.table("robot")
    dt_ = top.table("door")
    lo_h, hi_h = HANDLE_HEIGHT_RANGE
    handle_height = dt_.number(
        "handle_height", DEFAULT_HANDLE_HEIGHT, low=lo_h, high=hi_h, unit="m"
    )
    handle_offset = dt_.number("handle_offset", DEFAULT_HANDLE_OFFSET, low=0.0, high=0.3, unit="m")
    robot = _parse_robot(rt, dt_, handle_height, handle_offset)
    shape = robot.shape

    hinge = dt_.vector("hinge", 2, unit="m")
    closed = dt_.number("closed_angle_deg", unit="deg")
    swing = dt_.number("open_angle_deg", unit="deg")
    if swing == 0.0 or abs(swing) > 180.0:
        dt_.fail("open_angle_deg", swing, "must be non-zero and within [-180, 180] deg")
    width = dt_.number("width", low=0.0, low_open=True, unit="m")
    min_width = robot.passing_width + 2.0 * robot.safety_margin
    if shape.is_disc:
        needs = "2*(radius + safety_margin)"
    elif robot.drive == "unicycle":
        needs = "the footprint's y extent (a unicycle crosses driving along x) + 2*safety_margin"
    else:
        needs = "footprint width + 2*safety_margin"
    if width < min_width:
        dt_.fail(
            "width", width, f"is narrower than {needs} = {min_width:g} m: the base cannot pass"
        )
    handle = dt_.number("handle_distance", low=0.0, low_open=True, high=width, unit="m")
    lo_t, hi_t = DOOR_THICKNESS_RANGE
    thickness = dt_.number("thickness", DEFAULT_DOOR_THICKNESS, low=lo_t, high=hi_t, unit="m")
    handles = dt_.choice("handles", HANDLES, "both")
    physics = {
        "mass": dt_.number("mass", DEFAULT_DOOR_MASS, low=0.0, low_open=True,
                           high=MAX_DOOR_MASS, unit="kg"),
        "damping": dt_.number("damping", DEFAULT_DOOR_DAMPING, low=0.0, high=MAX_DOOR_TORQUE,
                              unit="N m s/rad"),
        "friction": dt_.number("friction", DEFAULT_DOOR_FRICTION, low=0.0, high=MAX_DOOR_TORQUE,
                               unit="N m"),
        "closer_stiffness": dt_.number("closer_stiffness", 0.0, low=0.0, high=MAX_DOOR_TORQUE,
                                       unit="N m/rad"),
    }  # fmt: skip
    # a door opened by less than 90 deg leaves the gap between its panel and the far jamb
    gap = width * math.sin(math.radians(min(abs(swing), 90.0)))
    if gap < min_width:
        dt_.fail(
            "open_angle_deg",
            swing,
            f"opens a gap of only {gap:.3f} m between the panel and "
            f"the far jamb, narrower than {needs} = {min_width:g} m: "
            "the base cannot pass; open the door further",
        )
    door = Door(
        hinge=(hinge[0], hinge[1]),
        closed_angle=math.radians(closed),
        swing=math.radians(swing),
        width=width,
        handle_distance=handle,
        handle_height=handle_height,
        handle_offset=handle_offset,
        thickness=thickness,
        handles=handles,
        **physics,
    )
    closest = shape.inradius_at(robot.arm_mount) + robot.safety_margin
    if robot.r_max < closest:
        what = "radius + safety_margin" if shape.is_disc else "arm mount to outline + safety_margin"
        rt.fail(
            "reach",
            list(robot.reach),
            f"r_max is less than {what} = {closest:g} m: the base can never come close "
            "enough to the handle",
        )

    wt = top.table("wall", {})
    extent = wt.number("extent", 5.0, low=MIN_WALL_EXTENT, unit="m")
    wall_thickness = wt.number(
        "thickness", DEFAULT_WALL_THICKNESS, low=0.0, high=MAX_WALL_THICKNESS, unit="m"
    )

    def pose(section: str) -> Pose:
        t = top.table(section)
        v = t.vector("pose", 3, unit="m, m, deg")
        return Pose(v[0], v[1], math.radians(v[2]))

    start, goal = pose("start"), pose("goal")

    bounds = None
    if "bounds" in data:
        bt = top.table("bounds")
        bx, by = bt.vector("x", 2, unit="m"), bt.vector("y", 2, unit="m")
        for key, b in (("x", bx), ("y", by)):
            if b[0] >= b[1]:
                bt.fail(key, b, "must be [min, max] with min < max [m]")
        bounds = ((bx[0], bx[1]), (by[0], by[1]))

    obstacles: list[Obstacle] = []
    raw_obs = top.raw("obstacles", [])
    if not isinstance(raw_obs, list):
        top.fail("obstacles", raw_obs, "must be an array of tables [[obstacles]]")
    if len(raw_obs) > MAX_OBSTACLES:
        raise SceneError(
            f"{source}: [[obstacles]] has {len(raw_obs)} entries, more than the limit of "
            f"{MAX_OBSTACLES} (each count compiles its own NLP); merge nearby discs into larger"
            " ones"
        )
    for i, item in enumerate(raw_obs):
        ot = _Table(item, f"obstacles[{i}]", source)
        c = ot.vector("center", 2, unit="m")
        obstacles.append(
            Obstacle((c[0], c[1]), ot.number("radius", low=0.0, low_open=True, unit="m"))
        )

    pt = top.table("planner", {})
    settings = PlannerSettings(
        duration=pt.number("duration", 20.0, low=0.0, low_open=True, unit="s"),
        steps=pt.integer("steps", DEFAULT_STEPS, low=10, high=MAX_STEPS),
        formulation=pt.choice("formulation", FORMULATIONS, "robust"),
        solver=pt.choice("solver", SOLVERS, "auto"),
        max_iterations=pt.integer("max_iterations", 3000, low=1, high=MAX_ITERATIONS),
        objective=pt.choice("objective", OBJECTIVES, "effort"),
        contacts=pt.choice("contacts", CONTACT_PLANS, "auto"),
    )
    if settings.contacts == "switch" and settings.formulation != "robust":
        pt.fail(
            "contacts",
            "switch",
            f'needs formulation = "robust" (the paper\'s formulation holds one contact); '
            f'formulation = "{settings.formulation}"',
        )
    if settings.objective == "time" and settings.formulation != "robust":
        pt.fail(
            "objective",
            "time",
            f'needs formulation = "robust" (free phase durations); formulation = '
            f'"{settings.formulation}" has a fixed step',
        )

    for i, o in enumerate(obstacles):
        reach_of_panel = _distance_to_swing(door, o.center)
        if reach_of_panel < o.radius:
            _Table({}, f"obstacles[{i}]", source).fail(
                "center",
                list(o.center),
                f"puts the disc (radius {o.radius:g} m) in the door's "
                f"swing, {reach_of_panel:.3f} m from the swept panel: the door could not open",
            )
    scene = Scene(
        robot=robot,
        door=door,
        start=start,
        goal=goal,
        wall_extent=extent,
        wall_thickness=wall_thickness,
        bounds=bounds,
        obstacles=tuple(obstacles),
        planner=settings,
        name=name,
    )
    _check_poses(scene, top)
    if settings.contacts == "switch" and scene.door_type != "pull":
        pt.fail(
            "contacts",
            "switch",
            "needs a pull door (a contact switch opens a pull door from its far face); this "
            'door is a push door: use contacts = "auto" or "grasp"',
        )
    return scene


def _parse_robot(rt: _Table, dt_: _Table, handle_height: float, handle_offset: float) -> Robot:
    """The [robot] section: a preset's values, then the keys given, which override them."""
    from . import robots  # local: robots imports this module's records

    defaults: dict[str, Any] = {}
    name = rt.raw("preset", None)
    if name is not None:
        if not isinstance(name, str) or name not in robots.PRESETS:
            known = tuple(robots.PRESETS)
            hint = difflib.get_close_matches(str(name), known, n=1)
            extra = f"did you mean {hint[0]!r}? " if hint else ""
            rt.fail(
                "preset", name, f"is not a known robot preset; {extra}known: {', '.join(known)}"
            )
        preset = robots.PRESETS[name]
        try:
            defaults = preset.robot_keys(handle_height, handle_offset)
        except ValueError as exc:
            dt_.fail("handle_height", handle_height, f"is out of the {name} arm's range: {exc}")
    given = [k for k in ("radius", "footprint") if k in rt.data]
    if len(given) == 2:
        rt.fail("footprint", rt.data["footprint"], "and radius are both given; give exactly one")
    if given:  # an explicit shape replaces the preset's
        defaults = {k: v for k, v in defaults.items() if k not in ("radius", "footprint")}
    elif not any(k in defaults for k in ("radius", "footprint")):
        rt.fail("radius", _MISSING, "is missing: give exactly one of radius and footprint")

    def get(key: str, fallback: Any = _MISSING) -> Any:
        return defaults.get(key, fallback)

    radius = footprint = None
    if "footprint" in rt.data or "footprint" in defaults:
        footprint = _footprint(rt, get("footprint"))
    else:
        radius = rt.number("radius", get("radius"), low=0.0, low_open=True, unit="m")
    margin = rt.number("safety_margin", get("safety_margin", 0.05), low=0.0, unit="m")
    reach = rt.vector("reach", 2, get("reach"), unit="m")
    if reach[0] < 0 or reach[0] >= reach[1]:
        rt.fail("reach", reach, "must be [r_min, r_max] with 0 <= r_min < r_max [m]")
    mount = rt.vector("arm_mount", 2, get("arm_mount", [0.0, 0.0]), unit="m")
    shape = Footprint.polygon(footprint) if footprint else Footprint.disc(radius or 0.0)
    if not shape.contains(mount):
        rt.fail("arm_mount", mount, "lies outside the base footprint; put the arm on the base")
    return Robot(
        drive=rt.choice("drive", DRIVES, get("drive")),
        radius=radius,
        safety_margin=margin,
        reach=(reach[0], reach[1]),
        max_speed=rt.number("max_speed", get("max_speed"), low=MIN_RATE, unit="m/s"),
        max_turn_rate=rt.number("max_turn_rate", get("max_turn_rate"), low=MIN_RATE, unit="rad/s"),
        max_door_rate=rt.number("max_door_rate", get("max_door_rate"), low=MIN_RATE, unit="rad/s"),
        footprint=footprint,
        arm_mount=(mount[0], mount[1]),
        arm_radius=rt.number("arm_radius", get("arm_radius", 0.0), low=0.0, high=0.5, unit="m"),
        preset=name,
    )


def _footprint(rt: _Table, default: Any) -> tuple[Point, ...]:
    value = rt.raw("footprint", default)
    ok = (
        isinstance(value, list)
        and len(value) >= 3
        and all(
            isinstance(v, list)
            and len(v) == 2
            and all(isinstance(c, int | float) and not isinstance(c, bool) for c in v)
            and all(math.isfinite(c) for c in v)
            for v in value
        )
    )
    if not ok:
        rt.fail("footprint", value, "must be a list of at least 3 [x, y] vertices [m]")
    if len(value) > MAX_FOOTPRINT_VERTICES:
        rt.fail(
            "footprint", value, f"has {len(value)} vertices; at most {MAX_FOOTPRINT_VERTICES} "
            "(outline a round base with a polygon of fewer corners, or give its radius)",
        )  # fmt: skip
    pts = tuple((float(x), float(y)) for x, y in value)
    try:
        Footprint.polygon(pts)
    except FootprintError as exc:
        rt.fail("footprint", value, f"{exc} (base frame: x forward, y left)")
    return pts


def _distance_to_swing(door: Door, p: Point) -> float:
    """Distance from ``p`` to the region the panel sweeps between closed and open [m]."""
    hx, hy = door.hinge
    r = math.hypot(p[0] - hx, p[1] - hy)
    ang = math.atan2(p[1] - hy, p[0] - hx)
    lo, hi = door.angle_range
    # angle of p relative to the swing, wrapped into [lo, lo + 2 pi)
    a = lo + (ang - lo) % (2.0 * math.pi)
    if a <= hi:  # inside the sector's angles: radial distance to the disc of radius width
        return max(0.0, r - door.width)
    from .geometry import point_segment_distance

    return min(
        point_segment_distance(p, door.hinge, door.free_edge(lo)),
        point_segment_distance(p, door.hinge, door.free_edge(hi)),
    )


def _out_of_box(section: str, q: Pose, box, shape, margin: float) -> tuple[str, str] | None:
    """(where, why) the base at pose ``q`` is not inside the ``[bounds]`` box, or None. The
    start's outline must be inside; the goal's must keep ``safety_margin`` from the box's sides,
    as the planner keeps it at every knot after the first (the polygon's corners, the disc's
    rim)."""
    (x0, x1), (y0, y1) = box
    if shape.is_disc:
        points, r = [(q.x, q.y)], shape.radius
    else:
        points, r = shape.world_vertices(q.x, q.y, q.heading).tolist(), 0.0
    d = min(min(px - x0, x1 - px, py - y0, y1 - py) for px, py in points) - r  # [m] inside
    if d < 0.0:
        return "outside", f"its outline stands {-d:.3f} m out; move the pose or widen the box"
    if section == "start" or d >= margin:
        return None
    return "too close to the sides of", (
        f"base clearance {d:.3f} m, less than safety_margin = {margin:g} m that the planner "
        "keeps; move the pose, widen the box or lower [robot] safety_margin"
    )


def _check_poses(scene: Scene, top: _Table) -> None:
    """Refuse start/goal poses that collide, lie outside the bounds, or do not cross the wall.

    The start is refused where the base outline overlaps a wall, the closed panel or an
    obstacle (the plan moves out of the margin from there). The goal is refused where the
    planner's covering discs (the base disc itself, for a disc base) come closer than
    safety_margin to a wall, the open panel or an obstacle: the planner keeps that clearance at
    every knot after the first, so a plan cannot end there.
    """
    from .geometry import point_segment_distance  # local: geometry is numpy-only and light

    door, robot = scene.door, scene.robot
    shape, margin = robot.shape, robot.safety_margin
    cover = robot.cover
    disc = "radius" if shape.is_disc else "covering-disc radius"

    def goal_gap(q: Pose, a: Point, b: Point) -> float:
        """Smallest covering-disc clearance to segment [a, b] at pose q [m]."""
        c, sn = math.cos(q.heading), math.sin(q.heading)
        return (
            min(
                point_segment_distance((q.x + c * ox - sn * oy, q.y + sn * ox + c * oy), a, b)
                for ox, oy in cover.centers
            )
            - cover.radius
        )

    def too_close(section: str, q: Pose, a: Point, b: Point, extra: float = 0.0) -> str | None:
        if section == "start":
            d = shape.distance_to_segment((q.x, q.y, q.heading), a, b) - extra
            if d > 0.0:
                return None
            return f"the base outline overlaps it (clearance {d:.3f} m); move the pose"
        d = goal_gap(q, a, b) - extra
        if d >= margin:
            return None
        return (
            f"base clearance {d:.3f} m to it (centre distance minus {disc}"
            f"{' and obstacle radius' * bool(extra)}), less than safety_margin = {margin:g} m "
            "that the planner keeps; move the pose or lower [robot] safety_margin"
        )

    for section, q, panel_angle in (
        ("start", scene.start, door.closed_angle),
        ("goal", scene.goal, door.open_angle),
    ):
        p = (q.x, q.y)
        key = "pose"
        fail = _Table({}, section, top.source).fail
        shown = [q.x, q.y, round(math.degrees(q.heading), 6)]
        side = scene.side_of_wall(p)
        if abs(side) < 1e-9:
            fail(key, shown, "lies on the wall line; put it on one side of the wall")
        segments = [*scene.wall_segments, (door.hinge, door.free_edge(panel_angle))]
        names = ["wall", "wall", "door panel"]
        for (a, b), what in zip(segments, names, strict=True):
            why = too_close(section, q, a, b)
            if why:
                opened = " (open)" if what == "door panel" and section == "goal" else ""
                fail(key, shown, f"is in collision with the {what}{opened}: {why}")
        for i, o in enumerate(scene.obstacles):
            why = too_close(section, q, o.center, o.center, o.radius)
            if why:
                fail(key, shown, f"is in collision with obstacles[{i}]: {why}")
        if scene.bounds is not None:
            (x0, x1), (y0, y1) = scene.bounds
            why = _out_of_box(section, q, scene.bounds, shape, margin)
            if why:
                fail(key, shown, f"puts the base {why[0]} [bounds] x = {[x0, x1]}, y = "
                     f"{[y0, y1]}: {why[1]}")  # fmt: skip
    if scene.side_of_wall((scene.goal.x, scene.goal.y)) * scene.start_side > 0:
        _Table({}, "goal", top.source).fail(
            "pose",
            [scene.goal.x, scene.goal.y],
            "is on the same side of the wall as the start: nothing to traverse",
        )


def write_scene(scene: Scene, path: str | Path) -> None:
    """Write ``scene`` as a TOML scene file that :func:`load_scene` reads back to the same scene."""
    Path(path).write_text(dumps_toml(scene.to_toml_dict()), encoding="utf-8")


def dumps_toml(data: Mapping[str, Any]) -> str:
    """Minimal TOML writer for the scene schema (scalars, number lists, tables, table arrays)."""

    def value(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, int):
            return str(v)
        if isinstance(v, float):
            return repr(v)
        if isinstance(v, str):
            v = v.replace("\\", "\\\\").replace('"', '\\"')  # control chars are illegal raw
            v = "".join(f"\\u{ord(c):04x}" if ord(c) < 0x20 or ord(c) == 0x7F else c for c in v)
            return '"' + v + '"'
        if isinstance(v, list | tuple):
            return "[" + ", ".join(value(x) for x in v) + "]"
        raise TypeError(f"cannot write {type(v).__name__} to TOML")

    lines: list[str] = []
    tables = []
    for k, v in data.items():
        if isinstance(v, Mapping) or (isinstance(v, list) and v and isinstance(v[0], Mapping)):
            tables.append((k, v))
        else:
            lines.append(f"{k} = {value(v)}")
    for k, v in tables:
        items = v if isinstance(v, list) else [v]
        for item in items:
            lines.append("")
            lines.append(f"[[{k}]]" if isinstance(v, list) else f"[{k}]")
            lines.extend(f"{kk} = {value(vv)}" for kk, vv in item.items())
    return "\n".join(lines) + "\n"
