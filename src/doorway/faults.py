"""Faults: where the simulated world and robot differ from what the planner was told.

A :class:`Faults` record holds every fault of one run at its magnitude (SI units; zero, or a
scale of one, is no fault). Two kinds act on the world before the run starts
(:meth:`Faults.world_scene`: the scene MuJoCo simulates, while the planner, the supervisor and
the IK keep the scene they were given); the others act in the loop
(:mod:`doorway.simulation`: measurements, actuators, the grasp).

The faults by name (:data:`KINDS`, the keys of ``doorway simulate --faults`` and ``doorway bench
--simulate --faults``):

- ``noise=SIGMA_XY[,SIGMA_HEADING]`` [m, rad]: Gaussian localisation noise on every measured
  base pose (one value: the same number for both).
- ``hinge=OFFSET[,ANGLE]`` [m, rad]: the real hinge lies ``OFFSET`` from the scene's, in a
  direction drawn from the seed, and the wall and the closed door are turned ``ANGLE`` about
  it (its sign drawn from the seed): a door whose pose was estimated, not measured.
- ``handle=OFFSET`` [m]: the real handle lies ``OFFSET`` along the panel from the scene's
  ``handle_distance`` (towards the hinge or the free edge, drawn from the seed; the other way
  where that one would leave the panel).
- ``damping=FACTOR`` [-]: the hinge's viscous damping and dry friction times ``FACTOR``.
- ``closer=SECONDS`` [s]: a door closer that takes the released door from 90 deg to 12 deg in
  ``SECONDS`` (ADA 2010 sec. 404.2.8.1 asks for at least 5 s): a spring of
  :data:`CLOSER_LATCH` times the hinge's friction at 12 deg, and the hydraulic damping that
  paces it (:func:`closer_for`).
- ``slip=FORCE`` [N]: the grasp breaks when it carries more than ``FORCE`` (its mean over a
  control period, from ``SimSettings.slip_settle`` after it closed); the supervisor grasps
  again (at most ``SimSettings.max_slips`` times, on a paused plan clock) or gives up.
- ``delay=PERIODS`` [control periods]: every command reaches the actuators this late.
- ``wheel_slip=FRACTION`` [-]: the base makes only ``1 - FRACTION`` of its commanded velocity.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

import numpy as np

from .exceptions import UsageError
from .scene import Scene
from .world import WorldSettings, door_inertia

CLOSER_START = math.radians(90.0)  # [rad] the closer's test: released at 90 deg ...
CLOSER_END = math.radians(12.0)  # [rad] ... timed to 12 deg (ADA 2010 sec. 404.2.8.1)
CLOSER_LATCH = 2.0  # [-] the closer's spring torque at 12 deg over the hinge's dry friction
CLOSER_LEAST_STIFFNESS = 2.0  # [N m/rad] the spring of a door without friction
HANDLE_MARGIN = 0.05  # [m] a moved handle stays this far from the hinge and the free edge


@dataclass(frozen=True)
class Faults:
    """The faults of one run (each zero, or one for a scale: none)."""

    noise_position: float = 0.0  # [m] localisation noise sigma on x and y
    noise_heading: float = 0.0  # [rad] localisation noise sigma on the heading
    hinge_offset: float = 0.0  # [m] the real hinge off the scene's
    hinge_rotation: float = 0.0  # [rad] the real wall and closed door turned about the hinge
    handle_offset: float = 0.0  # [m] the real handle along the panel off the scene's
    damping_scale: float = 1.0  # [-] hinge damping and friction times this
    closer_time: float = 0.0  # [s] a closer taking the door from 90 to 12 deg; 0: none
    slip_force: float = 0.0  # [N] the grasp breaks above this force; 0: never
    delay: int = 0  # [control periods] commands reach the actuators this late
    wheel_slip: float = 0.0  # [-] fraction of the base's commanded velocity lost
    seed: int = 0  # [-] draws of the noise and of the offsets' directions

    @property
    def nominal(self) -> bool:
        """No fault at all (the seed aside)."""
        return replace(self, seed=0) == Faults()

    @property
    def label(self) -> str:
        """The faults as ``doorway --faults`` text ("nominal" without any)."""
        parts = []
        for kind in KINDS.values():
            values = [getattr(self, f) for f in kind.fields]
            if any(v != getattr(Faults, f) for v, f in zip(values, kind.fields, strict=True)):
                parts.append(f"{kind.name}={','.join(f'{v:g}' for v in values)}")
        return " ".join(parts) or "nominal"

    def planned_scene(self, scene: Scene) -> Scene:
        """The scene the planner is given: ``scene``, with a closer fault's closer on its door
        (a closer hangs on the door for anyone to see; the planner keeps the let-go panel from
        swinging shut onto the robot). Every other fault stays unknown to the planner."""
        if self.closer_time <= 0:
            return scene
        door = Faults(closer_time=self.closer_time).world_scene(scene).door
        return replace(scene, door=replace(scene.door, closer_stiffness=door.closer_stiffness))

    def world_scene(self, scene: Scene) -> Scene:
        """The scene MuJoCo simulates: ``scene`` with the hinge, handle, damping and closer
        faults applied (the same scene when there are none)."""
        rng = np.random.default_rng([self.seed, 1])
        door = scene.door
        if self.hinge_offset or self.hinge_rotation:
            direction = rng.uniform(0.0, 2.0 * math.pi)
            turn = self.hinge_rotation * (1.0 if rng.uniform() < 0.5 else -1.0)
            c, s = math.cos(turn), math.sin(turn)
            hx, hy = door.hinge
            # rotate about the hinge, then move it: p -> R (p - h) + h + offset
            offset = (
                self.hinge_offset * math.cos(direction),
                self.hinge_offset * math.sin(direction),
            )
            shift = (hx - (c * hx - s * hy) + offset[0], hy - (s * hx + c * hy) + offset[1])
            door = scene.transformed(turn, shift).door
        if self.handle_offset:
            along = self.handle_offset * (1.0 if rng.uniform() < 0.5 else -1.0)
            lo, hi = HANDLE_MARGIN, door.width - HANDLE_MARGIN
            if not lo <= door.handle_distance + along <= hi:
                along = -along  # off the panel that way: the other way
            if not lo <= door.handle_distance + along <= hi:
                raise UsageError(
                    f"handle={self.handle_offset:g}: the handle {door.handle_distance:g} m from "
                    f"the hinge of a {door.width:g} m panel leaves it moved either way; give an "
                    f"offset that keeps it {lo:g} to {hi:g} m from the hinge"
                )
            door = replace(door, handle_distance=door.handle_distance + along)
        if self.damping_scale != 1.0:
            door = replace(
                door,
                damping=door.damping * self.damping_scale,
                friction=door.friction * self.damping_scale,
            )
        if self.closer_time > 0:
            stiffness, damping = closer_for(
                self.closer_time, door.mass, door.width, door.thickness, door.damping,
                door.friction,
            )  # fmt: skip
            door = replace(door, closer_stiffness=stiffness, damping=damping)
        return scene if door == scene.door else replace(scene, door=door)


@dataclass(frozen=True)
class FaultKind:
    """One ``--faults`` key: the :class:`Faults` fields its values set, their units and
    ranges."""

    name: str
    fields: tuple[str, ...]
    units: tuple[str, ...]
    ranges: tuple[tuple[float, float], ...]  # [lo, hi] of each value
    help: str
    integer: bool = False
    least_values: int = 1  # values that must be given; the rest default (noise: to the first)
    metavar: str = "VALUE"  # how --help writes the values

    @property
    def flag(self) -> str:
        """The option of ``doorway simulate`` that sets this fault alone."""
        return "--" + self.name.replace("_", "-")

    def parse(self, text: str, option: str | None = None) -> dict[str, float | int]:
        """The fields of ``KEY=TEXT``; a bad value raises :class:`UsageError` naming it and
        ``option`` (default ``--faults KEY=TEXT``)."""
        where = option or f"--faults {self.name}={text}"
        parts = [p.strip() for p in text.split(",")]
        n = len(self.fields)
        if not self.least_values <= len(parts) <= n:
            want = f"{n}" if self.least_values == n else f"{self.least_values} to {n}"
            raise UsageError(
                f"{where}: give {want} comma-separated value(s) "
                f"[{', '.join(self.units)}] ({self.help})"
            )
        out: dict[str, float | int] = {}
        for i, (field, unit, (lo, hi)) in enumerate(
            zip(self.fields, self.units, self.ranges, strict=True)
        ):
            if i >= len(parts):
                out[field] = out[self.fields[0]] if self.name == "noise" else 0.0
                continue
            try:
                value: float | int = int(parts[i]) if self.integer else float(parts[i])
            except ValueError:
                kind = "an integer" if self.integer else "a number"
                raise UsageError(f"{where}: {parts[i]!r} is not {kind} [{unit}]") from None
            if not (math.isfinite(value) and lo <= value <= hi):
                units = "" if unit == "-" else f" {unit}"  # a factor or a fraction: none
                raise UsageError(f"{where}: {parts[i]} must be in [{lo:g}, {hi:g}]{units}")
            out[field] = value
        return out


KINDS = {
    k.name: k
    for k in (
        FaultKind(
            "noise", ("noise_position", "noise_heading"), ("m", "rad"), ((0, 1), (0, 1)),
            "localisation noise sigma of position and heading", metavar="M[,RAD]",
        ),
        FaultKind(
            "hinge", ("hinge_offset", "hinge_rotation"), ("m", "rad"), ((0, 0.5), (0, 0.5)),
            "the real hinge off the scene's and the wall turned about it", metavar="M[,RAD]",
        ),
        FaultKind(
            "handle", ("handle_offset",), ("m",), ((0, 0.5),),
            "the real handle off the scene's along the panel", metavar="M",
        ),
        FaultKind(
            "damping", ("damping_scale",), ("-",), ((0, 100),),
            "the hinge's damping and friction times this", metavar="FACTOR",
        ),
        FaultKind(
            "closer", ("closer_time",), ("s",), ((0.5, 120),),
            "a closer that closes the door from 90 to 12 deg in this time", metavar="SECONDS",
        ),
        FaultKind("slip", ("slip_force",), ("N",), ((1, 1e5),), "the grasp breaks above this",
                  metavar="NEWTONS"),
        FaultKind(
            "delay", ("delay",), ("control periods",), ((0, 50),),
            "commands reach the actuators this late", integer=True, metavar="PERIODS",
        ),
        FaultKind(
            "wheel_slip", ("wheel_slip",), ("-",), ((0, 0.9),),
            "fraction of the base's commanded velocity lost", metavar="FRACTION",
        ),
    )
}  # fmt: skip


def parse_fault(token: str) -> dict[str, float | int]:
    """The :class:`Faults` fields of one ``KEY=VALUES`` token."""
    key, eq, text = token.partition("=")
    key = key.strip()
    if not eq or key not in KINDS:
        import difflib

        hint = [] if key in KINDS else difflib.get_close_matches(key, list(KINDS), n=1)
        known = ", ".join(f"{k.name}=[{','.join(k.units)}]" for k in KINDS.values())
        raise UsageError(
            f"--faults {token!r}: "
            + (f"{key!r} is not a fault" if eq else f"write {key or 'KEY'}=VALUES")
            + (f"; did you mean {hint[0]!r}?" if hint else "")
            + f"; faults: {known}"
        )
    return KINDS[key].parse(text)


def parse_faults(tokens: list[str], seed: int = 0) -> Faults:
    """One :class:`Faults` with every token's fault (``["noise=0.02", "delay=2"]``)."""
    values: dict[str, float | int] = {}
    for token in tokens:
        values.update(parse_fault(token))
    return Faults(seed=seed, **values)


def fault_groups(tokens: list[str]) -> list[Faults]:
    """The groups of ``bench --simulate --faults``: nominal first, then one per token (a key
    given twice is two levels of that fault). A token that is no fault (``delay=0``,
    ``damping=1``) or repeats an earlier group (``noise=0.02`` beside ``noise=0.02,0.02``)
    raises :class:`UsageError` naming it: its rows would overwrite the other group's."""
    groups = [Faults()]
    seen: dict[str, str] = {}
    for token in tokens:
        f = Faults(**parse_fault(token))
        if f.nominal:
            raise UsageError(
                f"--faults {token!r} is no fault (the nominal runs are always included); "
                f"give a level that is one, e.g. {_example(token)}"
            )
        if f.label in seen:
            raise UsageError(
                f"--faults {token!r} is the same group as {seen[f.label]} ({f.label}); "
                "give each fault level once"
            )
        seen[f.label] = repr(token)
        groups.append(f)
    return groups


def _example(token: str) -> str:
    key = token.partition("=")[0].strip()
    return {"damping": "damping=3", "delay": "delay=1", "noise": "noise=0.02,0.035",
            "hinge": "hinge=0.03,0.035", "handle": "handle=0.03", "wheel_slip": "wheel_slip=0.1"
            }.get(key, f"{key}=…")  # fmt: skip


def magnitude(f: Faults) -> tuple[str, float]:
    """(fault name, its first value) of a one-fault group; ("nominal", 0.0) without one. A
    fault is named when any of its values is set (``hinge=0,0.035`` is a hinge fault at 0 m)."""
    for kind in KINDS.values():
        if any(getattr(f, name) != getattr(Faults, name) for name in kind.fields):
            return kind.name, float(getattr(f, kind.fields[0]))
    return "nominal", 0.0


# ---- the closer ----------------------------------------------------------------------------


def closing_time(
    stiffness: float, damping: float, inertia: float, friction: float, limit: float = 120.0
) -> float:
    """[s] for a door released at rest at 90 deg to reach 12 deg under a spring ``stiffness``
    [N m/rad] towards closed, viscous ``damping`` [N m s/rad] and dry ``friction`` [N m]
    (``inertia`` [kg m^2] about the hinge); ``inf`` when it stops before (or after ``limit``)."""
    dt = 2e-3
    angle, rate, t = CLOSER_START, 0.0, 0.0
    while angle > CLOSER_END:
        torque = -stiffness * angle - damping * rate
        if rate == 0.0 and abs(torque) <= friction:
            return math.inf  # the friction holds it
        torque -= math.copysign(friction, rate if rate != 0.0 else torque)
        rate += dt * torque / inertia
        if rate > 0.0:  # turned back by the friction: at rest
            rate = 0.0
        angle += dt * rate
        t += dt
        if t > limit:
            return math.inf
    return t


@functools.lru_cache(maxsize=64)
def closer_for(
    seconds: float,
    mass: float,
    width: float,
    thickness: float,
    damping: float,
    friction: float,
    height: float = WorldSettings.door_height,
) -> tuple[float, float]:
    """(closer stiffness [N m/rad], the hinge's damping with the closer's [N m s/rad]) that take
    a panel of ``mass`` [kg], ``width`` and ``thickness`` [m] with hinge ``damping`` and
    ``friction`` from 90 to 12 deg in ``seconds`` (``height`` [m]: the simulated panel's,
    ``WorldSettings.door_height``). The spring holds :data:`CLOSER_LATCH` times
    the friction at 12 deg (so that it latches); the damping is found by bisection and is never
    below the hinge's own (a door that its own damping slows beyond ``seconds`` keeps it)."""
    inertia = door_inertia(mass, width, height, thickness)[2] + mass * (width / 2) ** 2
    stiffness = max(CLOSER_LATCH * friction / CLOSER_END, CLOSER_LEAST_STIFFNESS)
    lo, hi = damping, max(4.0 * damping, 10.0)
    if closing_time(stiffness, lo, inertia, friction) >= seconds:
        return stiffness, lo
    while closing_time(stiffness, hi, inertia, friction) < seconds:
        hi *= 2.0
    while hi - lo > 1e-3 * hi:
        mid = 0.5 * (lo + hi)
        faster = closing_time(stiffness, mid, inertia, friction) < seconds
        lo, hi = (mid, hi) if faster else (lo, mid)
    return stiffness, 0.5 * (lo + hi)
