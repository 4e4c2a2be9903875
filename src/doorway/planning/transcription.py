"""Multiple-shooting transcription of the door NLP: declared once per structure, filled per scene.

The symbolic NLP depends only on a :class:`~doorway.planning.problem.Structure` (formulation,
drive, steps, number of disc obstacles, objective, whether there is a bounds box, covering discs,
arm model, the footprint's corners the box holds), which decides its terms
(:func:`~doorway.planning.problem.problem_for`). Everything that differs between scenes of one
structure — start, goal, hinge, door size and swing, walls, discs, limits, horizon, where the
manipulation phase lies — is a *parameter* ``p``, each declared by name by the terms that use
it; the bounds ``lbw/ubw, lbg/ubg`` are constants of the structure.
For that the variables are scaled: controls by their limits (``u / u_max`` in [-1, 1]), the door
angle as the opening fraction ``sigma`` (0 closed, 1 open), the free pieces' steps by ``T / N``;
the start pose and the goal box are rows of ``g``, the reach annulus and the held door go through
per-stage parameters. So :func:`template` builds the CasADi expressions once, :func:`build_nlp`
only computes numbers, and a solver built from a template is reused for every scene (see
:mod:`doorway.planning.solvers`; CasADi's Fatrop interface needs the constant bounds).

Layout, stage by stage (what a structure-exploiting solver such as Fatrop expects)::

    w = [x_0, u_0, x_1, u_1, ..., u_{N-1}, x_N]
    g = [dyn_0, path_0, dyn_1, path_1, ..., dyn_{N-1}, path_{N-1}, path_N]

``dyn_k = x_{k+1} - F(x_k, u_k)`` closes the gap to the next stage and ``path_k`` depends on
``(x_k, u_k)`` only; three stage functions (first, middle, last; ``Template.stages``) produce
them from the terms, and :mod:`doorway.planning.codegen` maps their derivatives over the
horizon. With ``objective = "time"``, and for a contact switch under either objective, the
step lengths of the schedule's pieces (approach, each contact, its release, the way on;
``Guess.pieces``) are carried as constant states ``tau`` (``tau_{k+1} = tau_k``), the standard
way to give a stage-wise solver a global variable; step k uses ``dt_k = (T / N) e_k . tau_k``
with the one-hot piece ``e_k`` a parameter, so the switching times are decision variables. A
push's point along the panel is one more constant state, ``s_push``. Otherwise (one contact,
``objective = "effort"``) every step is ``T / N``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from functools import cached_property, lru_cache
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from ..kinematics import unwrap_near
from ..scene import Scene
from .formulation import PHASE_DT_RANGE, PHASE_DT_RANGE_TIME, Formulation
from .model import CoupledModel
from .problem import Structure, problem_for, structure_of
from .terms.base import (
    BASE_HELD,
    CONTACT,
    MOVING,
    N_PIECES,
    N_STAGE_PARAMS,
    STAGE_KINDS,
    Parameters,
    Problem,
    SceneData,
    Stage,
)
from .terms.grasp import push_span

if TYPE_CHECKING:  # a type only: the guess's code does not decide the NLP's
    from .guess import Guess


@dataclass
class Template:
    """The symbolic NLP of one :class:`Structure` (built once, see :func:`template`)."""

    structure: Structure
    problem: Problem  # its terms, in order, and their parameters
    p: ca.SX
    params: Parameters
    g_names: list[str]
    equality: list[bool]  # per row of g: an equality constraint
    nx: int  # stage state size (4, plus the pieces' steps when free, plus a push's point)
    nu: int
    reach_rows: np.ndarray  # row of g of the reach constraint at knot k, (N+1,), -1 if none
    door_rate_cols: np.ndarray  # index in w of omega_door of step k, (N,)
    tau_cols: np.ndarray  # index in w of the pieces' steps at knot 0, (Structure.pieces,)
    push_col: int  # index in w of a push's point s_push at knot 0 (-1: none)
    lbw: np.ndarray  # bounds of w and g: constants of the structure
    ubw: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    stages: dict[str, ca.Function]  # "first", "middle", "last": (x, [u, x_next], p, p_stage)
    n_global_params: int  # p = [scene parameters (this many), per-stage parameters]
    n_stage_params: int  # per-stage parameters per knot

    @property
    def n_steps(self) -> int:
        return self.structure.steps

    @property
    def n_w(self) -> int:
        return self.lbw.size

    @property
    def n_g(self) -> int:
        return self.lbg.size

    @cached_property
    def _flat(self) -> tuple[ca.SX, ca.SX, ca.SX]:
        return _compose(self)

    @property
    def w(self) -> ca.SX:
        """The decision variables of the flat SX NLP (composed on first use: the compiled
        problem of :mod:`doorway.planning.codegen` works from the stage functions alone)."""
        return self._flat[0]

    @property
    def f(self) -> ca.SX:
        return self._flat[1]

    @property
    def g(self) -> ca.SX:
        return self._flat[2]

    def state_cols(self, k: int) -> slice:
        start = k * (self.nx + self.nu)
        return slice(start, start + self.nx)

    def control_cols(self, k: int) -> slice:
        start = k * (self.nx + self.nu) + self.nx
        return slice(start, start + self.nu)


@dataclass
class NLP:
    """A template with numbers: ``min f(w; p) s.t. lbg <= g(w; p) <= ubg, lbw <= w <= ubw``."""

    template: Template
    p: np.ndarray
    lbw: np.ndarray
    ubw: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    w0: np.ndarray
    phase_of_step: np.ndarray  # (N,) piece index of every step (zeros when not phased)
    fixed_dt: float  # [s] T / N: the step when not free, the unit of tau when free
    reach_knots: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    door_moving: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))  # (N,)
    base_held: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))  # (N,)
    push_span: tuple[float, float] = (0.0, 0.0)  # [m] a free push point: lo + span * s_push
    closed_angle: float = 0.0  # [rad] theta_door = closed_angle + swing * sigma
    swing: float = 1.0  # [rad]
    control_limits: np.ndarray = field(default_factory=lambda: np.ones(0))  # u = limits * u_scaled
    # [s] declaring the structure's template in this call (0 when an earlier call had): once
    # per structure and process, like loading its compiled solver (see build_nlp)
    declare_time_s: float = 0.0

    @property
    def n_steps(self) -> int:
        return self.template.n_steps

    @property
    def g_names(self) -> list[str]:
        return self.template.g_names

    def unpack(self, wopt: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t (N+1), states (N+1, 4), controls (N, nu)) from a solution vector."""
        tp = self.template
        wopt = np.asarray(wopt, dtype=float).ravel()
        n, nx = tp.n_steps, tp.nx
        stages = wopt[: n * (nx + tp.nu)].reshape(n, nx + tp.nu)  # [x_k, u_k] per row
        states = np.vstack([stages[:, :4], wopt[n * (nx + tp.nu) :][:4]])
        states[:, 3] = self.closed_angle + self.swing * states[:, 3]
        controls = stages[:, nx:] * self.control_limits
        controls[:, -1] *= self.door_moving  # a held door's rate only enters the cost: exactly 0
        if self.base_held.size:
            controls[self.base_held, :-1] = 0.0  # the same for a held base (the release)
        if tp.tau_cols.size:
            step = self.fixed_dt * wopt[tp.tau_cols][self.phase_of_step]  # tau in units of T/N
        else:
            step = np.full(n, self.fixed_dt)
        t = np.concatenate([[0.0], np.cumsum(step)])
        return t, states, controls

    def push_distance(self, wopt: np.ndarray) -> float | None:
        """A push's point from the hinge along the panel [m] in a solution (None: not free)."""
        if self.template.push_col < 0:
            return None
        lo, span = self.push_span
        return float(lo + span * np.asarray(wopt, dtype=float).ravel()[self.template.push_col])


@dataclass
class StageRows:
    """The rows one kind of stage contributes to g, with their names and bounds."""

    names: list[str] = field(default_factory=list)
    lbg: list[float] = field(default_factory=list)
    ubg: list[float] = field(default_factory=list)
    exprs: list[ca.SX] = field(default_factory=list)

    def add(self, name: str, expr: ca.SX, lo: float, hi: float) -> None:
        n = expr.numel()
        self.exprs.append(expr)
        self.names.extend([name] * n)
        self.lbg.extend([lo] * n)
        self.ubg.extend([hi] * n)

    def index(self, name: str) -> int:
        return self.names.index(name) if name in self.names else -1


# more than the structures `doorway bench --n 500` meets (106 with and without the midpoint
# clearance, switch variants besides): an evicted template is declared again, and its time
# billed as a build again (declare_time_s)
@lru_cache(maxsize=192)
def template(structure: Structure) -> Template:
    """Declare the paper's NLP (eqs. 11-15) for one structure, scene data as parameters.

    The NLP is laid out stage by stage: three CasADi functions (the first stage, any middle
    stage, the last knot) give each stage's rows of g and its share of the cost from
    ``(x_k, u_k, x_{k+1})``, the scene's parameters and that stage's own parameters, by
    iterating the structure's terms (:func:`~doorway.planning.problem.problem_for`). They are
    mapped over the stages by :mod:`doorway.planning.codegen`, and composed into one flat SX NLP
    on first use (``Template.w/f/g``). Every bound is a constant of the structure (see the module
    docstring), so scenes differ only in ``p`` and the initial guess.
    """
    N = structure.steps
    model = CoupledModel(structure.drive)
    nu = model.nu
    nx = model.nx + structure.pieces + int(structure.push_point)
    problem = problem_for(structure)
    P = problem.params
    n_global = P.size
    P.add("stage", N_STAGE_PARAMS * (N + 1))  # the per-stage parameters, knot after knot

    x, xn = ca.SX.sym("x", nx), ca.SX.sym("x_next", nx)
    u = ca.SX.sym("u", nu)
    pg = ca.vertcat(*P.syms[:-1])  # the scene's parameters
    ps = ca.SX.sym("p_stage", N_STAGE_PARAMS)  # this stage's parameters
    kinds = {k: _stage(k, structure, problem, (x, u, xn, ps)) for k in STAGE_KINDS}
    functions = {}
    for kind, (rows, cost) in kinds.items():
        args = [x, pg, ps] if kind == "last" else [x, u, xn, pg, ps]
        names = ["x", "p", "p_stage"] if kind == "last" else ["x", "u", "x_next", "p", "p_stage"]
        functions[kind] = ca.Function(
            f"stage_{kind}", args, [ca.vertcat(*rows.exprs), cost], names, ["g", "cost"]
        )

    # ---- the rows of g, stage after stage (the flat SX NLP is composed by _compose) -----------
    g_names: list[str] = []
    lbg: list[float] = []
    ubg: list[float] = []
    reach_rows = np.full(N + 1, -1, dtype=int)
    for k in range(N + 1):
        rows = kinds[_stage_kind(k, N)][0]
        if rows.index("reach") >= 0:
            reach_rows[k] = len(g_names) + rows.index("reach")
        g_names += rows.names
        lbg += rows.lbg
        ubg += rows.ubg
    lbw, ubw = _variable_bounds(structure, nx, nu)
    lbg_a, ubg_a = np.array(lbg, dtype=float), np.array(ubg, dtype=float)

    return Template(
        structure=structure,
        problem=problem,
        p=ca.vertcat(*P.syms),
        params=P,
        g_names=g_names,
        equality=list(lbg_a == ubg_a),
        nx=nx,
        nu=nu,
        reach_rows=reach_rows,
        door_rate_cols=np.arange(N) * (nx + nu) + nx + nu - 1,
        tau_cols=np.arange(model.nx, model.nx + structure.pieces),  # empty unless free
        push_col=model.nx + structure.pieces if structure.push_point else -1,
        lbw=lbw,
        ubw=ubw,
        lbg=lbg_a,
        ubg=ubg_a,
        stages=functions,
        n_global_params=n_global,
        n_stage_params=N_STAGE_PARAMS,
    )


def _stage(
    kind: str, structure: Structure, problem: Problem, symbols: tuple[ca.SX, ...]
) -> tuple[StageRows, ca.SX]:
    """Rows and cost of a "first", "middle" or "last" stage: every term that applies to it, in
    the order of the problem (a phase-restricted term's rows times that phase's indicator)."""
    form = structure.formulation
    model = CoupledModel(structure.drive)
    core = {prm.name: problem.params.symbol(prm.name) for prm in problem.core}
    step = model.exact_step if form.dynamics == "exact" else model.euler_step
    s = Stage(
        kind,
        model,
        step,
        core,
        symbols,
        phased=structure.phased,
        pieces=structure.pieces,
        push_point=structure.push_point,
    )
    rows, cost = StageRows(), ca.SX(0)
    for term in problem.terms:
        if kind not in term.stages:
            continue
        value = term.expr(s, problem.symbols(term))
        if term.is_cost:
            cost += value
            continue
        if term.phase is not None:
            value = s.indicator[term.phase] * value
        rows.add(term.name, value, term.lower, term.upper)
    return rows, cost


def _variable_bounds(structure: Structure, nx: int, nu: int) -> tuple[np.ndarray, np.ndarray]:
    """Bounds on w, constants of the structure: the scaled controls in [-1, 1], sigma in [0, 1]
    (rows instead where phased, see below), the pieces' steps tau in their range, a push's point
    s_push in [0, 1].

    Phased, sigma has no variable bounds (except at the last knot under a quadratic terminal
    cost, where it may end anywhere in [0, 1]): where the door is held the dynamics pin it to
    0 or 1, and a bound that can only hold with equality leaves an interior-point method no
    interior (its multipliers blow up, every step needs refinement and regularisation: ~20 %
    more time per iteration). Instead sigma = 0 at the start and 1 at the end are equality
    rows and 0 <= sigma <= 1 is a row of the knots where the door moves ("door_range").
    """
    N, inf = structure.steps, math.inf
    terminal = structure.formulation.terminal
    n_tau, n_push = structure.pieces, int(structure.push_point)
    shortest = PHASE_DT_RANGE_TIME[0] if structure.objective == "time" else PHASE_DT_RANGE[0]
    x_lb = [-inf, -inf, -inf, 0.0] + [shortest] * n_tau + [0.0] * n_push
    x_ub = [inf, inf, inf, 1.0] + [PHASE_DT_RANGE[1]] * n_tau + [1.0] * n_push
    lbw, ubw = [], []
    for k in range(N + 1):
        lo, hi = list(x_lb), list(x_ub)
        if structure.sigma_rows and (k < N or terminal == "constrained"):
            lo[3], hi[3] = -inf, inf  # rows instead
        elif k == 0:
            lo[3] = hi[3] = 0.0  # the door starts closed
        elif k == N and terminal == "constrained":
            lo[3] = hi[3] = 1.0  # and ends open
        lbw += lo
        ubw += hi
        if k < N:
            lbw += [-1.0] * nu
            ubw += [1.0] * nu
    return np.array(lbw), np.array(ubw)


def _stage_kind(k: int, n_steps: int) -> str:
    return "first" if k == 0 else ("last" if k == n_steps else "middle")


def _compose(tp: Template) -> tuple[ca.SX, ca.SX, ca.SX]:
    """(w, f, g) of the flat SX NLP: the stage functions called on every stage of the horizon.

    Used by CasADi's SX virtual machine when no compiled problem is available, and by tests.
    """
    N, nx, nu = tp.n_steps, tp.nx, tp.nu
    xs = [ca.SX.sym(f"x{k}", nx) for k in range(N + 1)]
    us = [ca.SX.sym(f"u{k}", nu) for k in range(N)]
    pg = tp.p[: tp.n_global_params]
    stage_p = ca.reshape(tp.p[tp.n_global_params :], tp.n_stage_params, N + 1)
    w, g, f = [], [], ca.SX(0)
    for k in range(N + 1):
        fn = tp.stages[_stage_kind(k, N)]
        w.append(xs[k])
        if k < N:
            w.append(us[k])
            gk, ck = fn(xs[k], us[k], xs[k + 1], pg, stage_p[:, k])
        else:
            gk, ck = fn(xs[k], pg, stage_p[:, k])
        g.append(gk)
        f += ck
    return ca.vertcat(*w), f, ca.vertcat(*g)


def control_limits(scene: Scene) -> tuple[float, ...]:
    """u_max of each input: (v, omega, omega_door), omni (vx, vy, omega, omega_door)."""
    r = scene.robot
    if r.drive == "unicycle":
        return (r.max_speed, r.max_turn_rate, r.max_door_rate)
    return (r.max_speed, r.max_speed, r.max_turn_rate, r.max_door_rate)


def build_nlp(scene: Scene, guess: Guess, form: Formulation) -> NLP:
    """The NLP of ``scene`` in ``form``: the cached template plus this scene's numbers."""
    st = structure_of(scene, form)
    if st.phased and len(guess.schedule) > 1:  # a switch: its rows (push_only, reach_mid)
        push = any(c.mode == "push" for c in guess.schedule)
        st = replace(st, push=push, switch=True)
    if st.free_phases:
        st = replace(st, n_pieces=len(guess.pieces))
    misses, t0 = template.cache_info().misses, time.perf_counter()
    tp = template(st)
    declared = time.perf_counter() - t0 if template.cache_info().misses > misses else 0.0
    N, T = st.steps, scene.planner.duration
    goal_heading = unwrap_near(
        scene.goal.heading,
        float(guess.states[-1, 2]) if form.guess != "straight" else scene.start.heading,
    )
    limits = control_limits(scene)
    values = tp.params.values(SceneData(scene, guess, form, goal_heading, limits))
    stage, phase_of_step, moving, manip_knots = _stage_parameters(st, guess, scene)
    held = stage[:N, BASE_HELD].astype(bool)
    values["stage"] = stage
    p = tp.params.pack(values)
    door = scene.door
    span = push_span(scene)
    return NLP(
        template=tp,
        p=p,
        lbw=tp.lbw.copy(),
        ubw=tp.ubw.copy(),
        lbg=tp.lbg.copy(),
        ubg=tp.ubg.copy(),
        w0=_initial_point(tp, scene, guess, limits, moving, held, span),
        phase_of_step=phase_of_step,
        fixed_dt=T / N,
        reach_knots=manip_knots,
        door_moving=moving,
        push_span=span,
        base_held=held,
        closed_angle=door.closed_angle,
        swing=door.swing,
        control_limits=np.array(limits),
        declare_time_s=declared,
    )


def _stage_parameters(
    st: Structure, guess: Guess, scene: Scene
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(per-stage parameters (N+1, N_STAGE_PARAMS), phase of each step, door moving on each step,
    knots of the contacts) from the guess's phases and contact schedule (not phased: no phase,
    the door free on every step, the start-side handle at every knot)."""
    N = st.steps
    stage = np.zeros((N + 1, N_STAGE_PARAMS))  # one row per knot
    schedule = guess.schedule if st.phased else ()
    _contact_columns(stage, schedule, scene)
    if not st.phased:
        return stage, np.zeros(N, dtype=int), np.ones(N, dtype=bool), np.zeros(0, dtype=int)
    counts = np.array(guess.pieces, dtype=int)
    phase_of_step = np.repeat(np.arange(counts.size), counts)  # the piece of each step
    manip = np.zeros(N + 1, dtype=bool)
    moving = np.zeros(N, dtype=bool)
    for c in schedule:  # knot 0 is fixed (the start, or a replan's measured state): no rows
        manip[max(c.first, 1) : c.last + 1] = True
        lo, hi = c.moving or (c.first, c.last)
        moving[lo:hi] = True  # the door is held outside the contacts
        stage[c.last : c.last + c.release, BASE_HELD] = 1.0  # the release: the base is held
    stage[:N, :N_PIECES] = np.eye(N_PIECES)[phase_of_step]
    stage[:N, MOVING] = moving
    stage[:, MOVING + 1] = manip  # PHASES[0]: the contacts' knots
    # PHASES[1]: the knots strictly inside the opening, where sigma is not pinned to 0 or 1 by
    # door_closed / door_open through the held steps: both steps around move, and between two
    # contacts of a switch every knot (the door stands part-open there)
    inside = np.zeros(N + 1, dtype=bool)
    inside[1:N] = moving[:-1] & moving[1:]
    inside[schedule[0].last : schedule[-1].first + 1] = True
    stage[:, MOVING + 2] = inside
    stage[schedule[-1].last :, MOVING + 3] = 1.0  # PHASES[2]: let go, from the last contact on
    return stage, phase_of_step, moving, np.flatnonzero(manip)


def _contact_columns(stage: np.ndarray, schedule, scene: Scene) -> None:
    """The contact of every knot (Stage.contact): each contact's values over its knots, and
    before, between and after them those of the next contact (the last one's after it), where
    the rows that use them are off; no schedule: the start-side handle everywhere."""
    door = scene.door
    push_offset = 0.5 * door.thickness  # a push touches the face itself
    lo, span = push_span(scene)

    def values(c) -> list[float]:
        sign = scene.start_side * (1.0 if c.face == "start_side" else -1.0)
        if c.mode == "push":  # its point lo + span * s_push, free along the panel
            return [sign, lo, push_offset, 1.0, span]
        return [sign, door.handle_distance, door.handle_offset, 0.0, 0.0]

    if not schedule:
        stage[:, CONTACT:] = [scene.start_side, door.handle_distance, door.handle_offset, 0.0, 0.0]
        return
    k = 0
    for c in schedule:
        stage[k : c.last + 1, CONTACT:] = values(c)
        k = c.last + 1
    stage[k:, CONTACT:] = values(schedule[-1])


def _initial_point(
    tp: Template,
    scene: Scene,
    guess: Guess,
    limits: tuple[float, ...],
    moving: np.ndarray,
    held: np.ndarray,
    span: tuple[float, float],
) -> np.ndarray:
    """The guess in the scaled variables (sigma, u / u_max; the pieces' steps tau at T / N, a
    push's point at the handle's distance)."""
    N, door = tp.n_steps, scene.door
    sigma = np.clip((guess.states[:, 3] - door.closed_angle) / door.swing, 0.0, 1.0)
    states = np.ones((N + 1, tp.nx))
    states[:, :3], states[:, 3] = guess.states[:, :3], sigma
    if tp.push_col >= 0:
        lo, width = span
        states[:, tp.push_col] = np.clip((door.handle_distance - lo) / max(width, 1e-9), 0, 1)
    controls = np.clip(guess.controls / np.array(limits), -1.0, 1.0)
    w0 = np.concatenate([np.hstack([states[:N], controls]).ravel(), states[N]])
    w0[tp.door_rate_cols[~moving]] = 0.0
    for k in np.flatnonzero(held):  # the base's inputs (all but the last, the door's)
        cols = tp.control_cols(k)
        w0[cols.start : cols.stop - 1] = 0.0
    return w0
