"""Term records: what a cost or a constraint of the door NLP is, and the problem collecting them.

A :class:`Term` is one named piece of the NLP: its rows of ``g`` (or its share of the cost) as a
function of a stage's symbols (:class:`Stage`) and of the parameters it declares by name
(:class:`Param`, each with how its value follows from the scene), the bounds of its rows, the
kinds of stage it applies to and, optionally, the phase it is restricted to. A :class:`Problem`
collects terms with :meth:`Problem.add`; :func:`doorway.planning.problem.problem_for` decides
which terms a structure has, and :func:`doorway.planning.transcription.template` builds each
stage by iterating them in the order they were added (that order is the order of the rows).
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from ..model import CoupledModel

if TYPE_CHECKING:
    from ...scene import Scene
    from ..formulation import Formulation
    from ..guess import Guess

# The pieces of the horizon between the contact schedule's events (each contact's first and last
# knot, and the end of its release): the approach, then per contact the contact, its release
# (a pull's) and the way on (to the next contact, or the exit; guess.Guess.pieces). With free
# piece steps (Structure.free_phases) each piece has its own step tau, a constant state.
MAX_CONTACTS = 2
N_PIECES = 3 * MAX_CONTACTS + 1

# The kinds of stage (one CasADi function each): the start knot with the first step, a knot with
# its step, and the last knot. Which knots form each phase is a per-stage parameter, so a term
# that holds in one phase only names that phase (Term.phase) instead of a kind of stage.
FIRST, MIDDLE, LAST = "first", "middle", "last"
STAGE_KINDS = (FIRST, MIDDLE, LAST)
EVERY = STAGE_KINDS
STEPS = (FIRST, MIDDLE)  # the knots with an input (all but the last)
PATH = (MIDDLE, LAST)  # the knots after the start (the start is a fixed, checked pose)
PHASES = ("manipulate", "manipulate_interior", "released")  # knots of the manipulation phase
# (both ends included), the knots strictly inside it, and the knots from the schedule's last
# contact's last one on (the door is let go; a door closer's rows hold there)
# The per-stage parameters, one column per knot: the one-hot piece of the step, the door moves
# on the step, the indicator of each of PHASES at the knot, the base is held on the step (the
# release, see guess.Guess.release), then the contact of the knot (doorway.contacts): its face
# (+1 the start side, -1 the other, times the scene's start side: the sign of the face's normal
# (-sin, cos) of the panel angle), its point's distance from the hinge along the panel [m], the
# point's offset off the panel's mid-plane towards that face [m], 1 for a push (0: a grasp), and
# the span [m] over which the point is free (a push's point, Structure.push_point: the point is
# distance + span * the state s_push in [0, 1]; 0 where it is fixed)
MOVING = N_PIECES
BASE_HELD = N_PIECES + 1 + len(PHASES)
CONTACT = BASE_HELD + 1
CONTACT_FIELDS = ("face_sign", "distance", "offset", "push", "span")
N_STAGE_PARAMS = CONTACT + len(CONTACT_FIELDS)


@dataclass(frozen=True)
class SceneData:
    """What parameter values are computed from (see :attr:`Param.value`)."""

    scene: Scene
    guess: Guess
    form: Formulation
    goal_heading: float  # [rad] the goal heading, unwrapped near where the guess ends
    limits: tuple[float, ...]  # the control limits, u = limits * u_scaled


@dataclass(frozen=True)
class Param:
    """One named parameter: a slice of ``p`` of ``size`` numbers, ``value(data)`` per scene."""

    name: str
    size: int
    value: Callable[[SceneData], Any]


@dataclass(frozen=True)
class Term:
    """A named cost or constraint of the NLP (a constraint when it has bounds).

    ``expr(stage, p)`` gives its rows ``lower <= expr <= upper`` (or its cost, when ``lower`` is
    None) on every stage whose kind is in ``stages``; ``p`` maps the names of ``params`` (and of
    :func:`core_params`) to their symbols. With ``phase`` the rows are multiplied by that phase's
    per-knot indicator (1 in the phase, 0 elsewhere), so they hold in that phase only.
    """

    name: str
    expr: Callable[[Stage, Mapping[str, ca.SX]], ca.SX]
    stages: tuple[str, ...]
    params: tuple[Param, ...] = ()
    lower: float | None = None
    upper: float | None = None
    phase: str | None = None  # one of PHASES, or None: every knot of its stages

    def __post_init__(self) -> None:
        if not set(self.stages) <= set(STAGE_KINDS) or (self.lower is None) != (self.upper is None):
            raise ValueError(f"term {self.name!r}: bad stages {self.stages} or bounds")
        if self.phase is not None and (self.phase not in PHASES or self.is_cost):
            raise ValueError(f"term {self.name!r}: a phase (one of {PHASES}) needs bounds")

    @property
    def is_cost(self) -> bool:
        return self.lower is None


Expr = Callable[["Stage", Mapping[str, ca.SX]], ca.SX]


def constraint(
    name: str,
    expr: Expr,
    lower: float,
    upper: float,
    stages: Sequence[str],
    params: Sequence[Param] = (),
    phase: str | None = None,
) -> Term:
    """A term of rows ``lower <= expr(stage, p) <= upper``."""
    return Term(name, expr, tuple(stages), tuple(params), float(lower), float(upper), phase)


def cost(name: str, expr: Expr, stages: Sequence[str], params: Sequence[Param] = ()) -> Term:
    """A term adding ``expr(stage, p)`` to the stage's cost."""
    return Term(name, expr, tuple(stages), tuple(params))


def core_params(nu: int) -> tuple[Param, ...]:
    """The parameters every stage uses (the door-angle scaling, the input scaling, the step)."""
    return (  # theta_door = closed_angle + swing * sigma
        Param("closed_angle", 1, lambda d: d.scene.door.closed_angle),
        Param("swing", 1, lambda d: d.scene.door.swing),
        Param("control_limits", nu, lambda d: d.limits),  # u = u_max * u_scaled
        Param("dt_nominal", 1, lambda d: d.scene.planner.duration / d.scene.planner.steps),  # T/N
    )


class Parameters:
    """Named slices of the parameter vector ``p``, allocated in order of declaration."""

    def __init__(self) -> None:
        self.slots: dict[str, tuple[int, int]] = {}
        self.syms: list[ca.SX] = []
        self.declared: dict[str, Param] = {}
        self.size = 0

    def add(self, name: str, n: int) -> ca.SX:
        """A new slice of ``n`` numbers (its value is given to :meth:`pack` by name)."""
        if name in self.slots:
            raise ValueError(f"parameter {name!r} is allocated twice")
        s = ca.SX.sym(name, n)
        self.slots[name] = (self.size, n)
        self.syms.append(s)
        self.size += n
        return s

    def declare(self, param: Param) -> ca.SX:
        """The symbol of ``param``: allocated on its first declaration, shared afterwards."""
        if param.name in self.declared:
            if self.slots[param.name][1] != param.size:
                raise ValueError(f"parameter {param.name!r} declared with two sizes")
            return self.syms[list(self.slots).index(param.name)]
        self.declared[param.name] = param
        return self.add(param.name, param.size)

    def symbol(self, name: str) -> ca.SX:
        return self.syms[list(self.slots).index(name)]

    def values(self, data: SceneData) -> dict[str, Any]:
        """The value of every declared parameter for one scene."""
        return {name: prm.value(data) for name, prm in self.declared.items()}

    def pack(self, values: Mapping[str, Any]) -> np.ndarray:
        p = np.zeros(self.size)
        missing = set(self.slots) - set(values)
        if missing:
            raise KeyError(f"parameters without a value: {sorted(missing)}")
        for name, v in values.items():
            i, n = self.slots[name]
            p[i : i + n] = np.ravel(np.asarray(v, dtype=float))
        return p


class Problem:
    """The terms of one NLP, in order, and the parameters they declare."""

    def __init__(self, nu: int) -> None:
        self.terms: list[Term] = []
        self.params = Parameters()
        self.core = core_params(nu)
        for prm in self.core:
            self.params.declare(prm)

    def add(self, term: Term) -> None:
        if any(t.name == term.name for t in self.terms):
            raise ValueError(f"term {term.name!r} added twice")
        for prm in term.params:
            self.params.declare(prm)
        self.terms.append(term)

    def symbols(self, term: Term) -> dict[str, ca.SX]:
        """The parameters ``term`` may use: the core ones and those it declares."""
        names = [prm.name for prm in (*self.core, *term.params)]
        return {name: self.params.symbol(name) for name in names}

    def names(self) -> list[str]:
        return [t.name for t in self.terms]


class Stage:
    """The symbols of one kind of stage and the quantities several terms share.

    ``x``, ``u``, ``x_next`` are the scaled variables (``x[3]`` is the opening fraction sigma);
    ``xp`` the physical state ``[x, y, theta_base, theta_door]``. On stages with an input:
    ``uk`` the physical input (the door rate zeroed where the door is held, the base's inputs
    during the release), ``dt`` the step and
    ``rel`` the step in units of ``T / N``. ``indicator[phase]`` is the per-knot indicator of a
    phase (see :data:`PHASES`), ``onehot`` the step's piece, ``moving`` whether the door moves.
    ``tau`` are the free pieces' steps (constant states, ``pieces`` of them; empty when the steps
    are T / N); ``contact["distance"]`` is the knot's contact point, a push's free one included.
    """

    def __init__(
        self,
        kind: str,
        model: CoupledModel,
        step: Callable[[ca.SX, ca.SX, ca.SX], ca.SX],
        core: Mapping[str, ca.SX],
        symbols: Sequence[ca.SX],
        *,
        phased: bool,
        pieces: int = 0,
        push_point: bool = False,
    ) -> None:
        x, u, x_next, ps = symbols
        self.kind, self.model, self.step = kind, model, step
        self.phased, self.free_phases = phased, pieces > 0
        self.x, self.u, self.x_next = x, u, x_next
        self.onehot, self.moving = ps[:N_PIECES], ps[MOVING]
        self.indicator = {name: ps[MOVING + 1 + i] for i, name in enumerate(PHASES)}
        self.base_held = ps[BASE_HELD]  # the base stands still on the step
        self.tau = x[model.nx : model.nx + pieces]  # the free pieces' steps, in units of T / N
        # the knot's contact: the sign of its face's normal, its point along the panel [m], off
        # the mid-plane [m], a push (1) or a grasp (0); a push's free point from its state
        self.contact = {f: ps[CONTACT + i] for i, f in enumerate(CONTACT_FIELDS)}
        self.push_state = x[model.nx + pieces] if push_point else None  # s_push in [0, 1]
        if push_point:
            self.contact["distance"] += self.contact["span"] * self.push_state
        self.xp = ca.vertcat(x[:3], core["closed_angle"] + core["swing"] * x[3])
        self._shared: dict[str, Any] = {}
        if kind == LAST:
            return
        nu = model.nu
        uk = u * core["control_limits"]  # physical input
        self.rel = ca.dot(self.onehot[:pieces], self.tau) if pieces else 1.0  # step / (T / N)
        if phased:  # the door is held outside the manipulation, the base during the release
            uk = ca.vertcat((1.0 - self.base_held) * uk[: nu - 1], self.moving * uk[nu - 1])
        self.uk = uk
        self.dt = core["dt_nominal"] * self.rel

    def shared(self, key: Hashable, build: Callable[[], Any]) -> Any:
        """``build()`` once per stage: one expression used by several terms (e.g. the arm's)."""
        if key not in self._shared:
            self._shared[key] = build()
        return self._shared[key]

    @property
    def midpoint(self) -> ca.SX:
        """The physical state half a step on from the knot (the exact step of the held input),
        for the rows the midpoint attempt adds; on stages with an input only."""
        return self.shared("midpoint_state", lambda: self.step(self.xp, self.uk, 0.5 * self.dt))


def body_point(xp: ca.SX, offset: ca.SX) -> ca.SX:
    """A base-frame point at the base pose of ``xp``, in the world [m]."""
    c, sn = ca.cos(xp[2]), ca.sin(xp[2])
    return xp[:2] + ca.vertcat(c * offset[0] - sn * offset[1], sn * offset[0] + c * offset[1])
