"""Multiple-shooting transcription of the door NLP: declared once per structure, filled per scene.

The symbolic NLP depends only on a :class:`Structure` (formulation, drive, steps, number of disc
obstacles, objective, whether there is a bounds box). Everything that differs between scenes of
one structure — start, goal, hinge, door size and swing, walls, discs, limits, horizon, where the
manipulation phase lies — is a *parameter* ``p``; the bounds ``lbw/ubw, lbg/ubg`` are constants
of the structure. For that the variables are scaled: controls by their limits (``u / u_max`` in
[-1, 1]), the door angle as the opening fraction ``sigma`` (0 closed, 1 open), the free phase
steps by ``T / N``; the start pose and the goal box are rows of ``g``, the reach annulus and the
held door go through per-stage parameters. So :func:`template` builds the CasADi expressions
once, :func:`build_nlp` only computes numbers, and a solver built from a template is reused for
every scene (see :mod:`doorway.planning.solvers`; CasADi's Fatrop interface needs the constant
bounds).

Layout, stage by stage (what a structure-exploiting solver such as Fatrop expects)::

    w = [x_0, u_0, x_1, u_1, ..., u_{N-1}, x_N]
    g = [dyn_0, path_0, dyn_1, path_1, ..., dyn_{N-1}, path_{N-1}, path_N]

``dyn_k = x_{k+1} - F(x_k, u_k)`` closes the gap to the next stage and ``path_k`` depends on
``(x_k, u_k)`` only; three stage functions (first, middle, last; ``Template.stages``) produce
them, and :mod:`doorway.planning.codegen` maps their derivatives over the horizon. With
``objective = "time"`` the three phase step lengths (approach, manipulate, exit) are carried as
constant states ``tau`` (``tau_{k+1} = tau_k``), the standard way to give a stage-wise solver a
global variable; step k uses ``dt_k = (T / N) e_k . tau_k`` with the one-hot phase ``e_k`` a
parameter. With ``objective = "effort"`` every step is ``T / N``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property, lru_cache

import casadi as ca
import numpy as np

from ..kinematics import unwrap_near
from ..scene import Scene
from .formulation import (
    GOAL_BOX,
    PHASE_DT_RANGE,
    PHASE_DT_RANGE_TIME,
    REACH_MARGIN,
    Formulation,
)
from .guess import Guess
from .model import CoupledModel
from .terms.equations import door_clearance, manipulation_penalty

N_PHASES = 3  # approach, manipulate, exit
ARM_FACE_ANGLE = math.radians(70.0)  # [rad] largest angle of the arm to the grasped face's
# normal (push doors): a shallower arm lays the forearm and fingers on the panel
ARM_MARGIN = 0.02  # [m] the arm model's clearance to the jambs beyond its link radius
ARM_HAND_LENGTH = 0.2  # [m] grip point to wrist: the arm segment kept off the jambs ends at the
# wrist (a handle 6 cm from the panel's edge takes the hand itself past the latch-side jamb)


@dataclass(frozen=True)
class Structure:
    """What fixes the shape of the NLP; scenes with equal structures share one solver."""

    formulation: Formulation
    drive: str  # "unicycle" or "omni"
    steps: int  # N
    obstacles: int  # number of disc obstacles
    objective: str = "effort"  # "effort" (duration fixed to T) or "time" (duration <= T, costed)
    bounded: bool = False  # the scene has a [bounds] box (four linear rows per knot)
    cover: int = 1  # covering discs of the base footprint (1: a disc base)
    arm: bool = False  # the planar arm model (mount -> handle with the link radius) while grasping

    @property
    def phased(self) -> bool:
        return self.formulation.reach == "phases"


def structure_of(scene: Scene, form: Formulation) -> Structure:
    return Structure(
        form,
        scene.robot.drive,
        scene.planner.steps,
        len(scene.obstacles),
        scene.planner.objective,
        scene.bounds is not None,
        len(scene.robot.shape.cover),
        scene.robot.arm_radius > 0.0,
    )


class _Params:
    """Named slices of the parameter vector, allocated in order."""

    def __init__(self) -> None:
        self.slots: dict[str, tuple[int, int]] = {}
        self.syms: list[ca.SX] = []
        self.size = 0

    def add(self, name: str, n: int) -> ca.SX:
        s = ca.SX.sym(name, n)
        self.slots[name] = (self.size, n)
        self.syms.append(s)
        self.size += n
        return s

    def pack(self, values: dict[str, np.ndarray | float | list[float]]) -> np.ndarray:
        p = np.zeros(self.size)
        missing = set(self.slots) - set(values)
        if missing:
            raise KeyError(f"parameters without a value: {sorted(missing)}")
        for name, v in values.items():
            i, n = self.slots[name]
            p[i : i + n] = np.ravel(np.asarray(v, dtype=float))
        return p


@dataclass
class Template:
    """The symbolic NLP of one :class:`Structure` (built once, see :func:`template`)."""

    structure: Structure
    p: ca.SX
    params: _Params
    g_names: list[str]
    equality: list[bool]  # per row of g: an equality constraint
    nx: int  # stage state size (4, plus the three phase steps when they are free: "time")
    nu: int
    reach_rows: np.ndarray  # row of g of the reach constraint at knot k, (N+1,), -1 if none
    door_rate_cols: np.ndarray  # index in w of omega_door of step k, (N,)
    tau_cols: np.ndarray  # index in w of the phase steps at knot 0, (3,) or empty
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
    phase_of_step: np.ndarray  # (N,) phase index of every step (zeros when not phased)
    fixed_dt: float  # [s] T / N: the step when not phased, the unit of tau when phased
    reach_knots: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    door_moving: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))  # (N,)
    closed_angle: float = 0.0  # [rad] theta_door = closed_angle + swing * sigma
    swing: float = 1.0  # [rad]
    control_limits: np.ndarray = field(default_factory=lambda: np.ones(0))  # u = limits * u_scaled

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
        if tp.tau_cols.size:
            step = self.fixed_dt * wopt[tp.tau_cols][self.phase_of_step]  # tau in units of T/N
        else:
            step = np.full(n, self.fixed_dt)
        t = np.concatenate([[0.0], np.cumsum(step)])
        return t, states, controls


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


@lru_cache(maxsize=64)
def template(structure: Structure) -> Template:
    """Declare the paper's NLP (eqs. 11-15) for one structure, scene data as parameters.

    The NLP is laid out stage by stage: three CasADi functions (the first stage, any middle
    stage, the last knot) give each stage's rows of g and its share of the cost from
    ``(x_k, u_k, x_{k+1})``, the scene's parameters and that stage's own parameters. They are
    mapped over the stages by :mod:`doorway.planning.codegen`, and composed into one flat SX NLP on
    first use (``Template.w/f/g``). Every bound is a constant of the structure (see the module
    docstring), so scenes differ only in ``p`` and the initial guess.
    """
    form, N = structure.formulation, structure.steps
    model = CoupledModel(structure.drive)
    nu = model.nu
    phased = structure.phased
    # the phase step lengths are free (constant states tau) only when the duration is costed;
    # with the duration fixed to T the steps are T/N, the phases sized by the guess
    free_phases = phased and structure.objective == "time"
    nx = model.nx + (N_PHASES if free_phases else 0)
    wts = form.weights
    P = _Params()
    start = P.add("start", 3)  # x, y, heading of the base at t = 0
    closed = P.add("closed_angle", 1)  # theta_door = closed + swing * sigma
    swing = P.add("swing", 1)
    inv_swing = P.add("inv_swing", 1)
    u_max = P.add("control_limits", nu)  # u = u_max * u_scaled
    dt_nom = P.add("dt_nominal", 1)  # T / N
    hinge = P.add("hinge", 2)
    seg_len = P.add("segment_length", 1)  # hinge -> handle (paper) or hinge -> free edge
    handle_d = P.add("handle_distance", 1)
    clear_r = P.add("clearance_radius", 1)  # R_base + d_s (of each covering disc)
    cover = [P.add(f"cover{i}", 2) for i in range(structure.cover)]  # disc centres, base frame
    mount = P.add("arm_mount", 2)  # the arm's base axis, base frame; reach is measured from it
    if structure.arm:
        arm_clear = P.add("arm_clearance", 1)  # arm link radius + d_s [m]
        arm_side = P.add("arm_side", 2)  # (on, cos of the largest arm-to-face-normal angle)
        face = P.add("face_sign", 1)  # +1/-1: the grasped face looks along +/- the panel normal
        grip_off = P.add("handle_offset", 1)  # grip point off the panel's mid-plane [m]
    walls = [(P.add(f"wall{i}_a", 2), P.add(f"wall{i}_b", 2)) for i in range(2)]
    discs = [(P.add(f"disc{i}_c", 2), P.add(f"disc{i}_r", 1)) for i in range(structure.obstacles)]
    goal = P.add("goal", 4)  # x, y, heading (unwrapped), open door angle
    box = P.add("bounds", 4) if structure.bounded else None  # x_lo, x_hi, y_lo, y_hi
    if phased:
        counts = P.add("phase_counts", N_PHASES)
        reach_mid = P.add("reach_mid", 1)  # (lo^2 + hi^2) / 2 of the annulus [m^2]
        reach_inv_half = P.add("reach_inv_half", 1)  # 2 / (hi^2 - lo^2) [1 / m^2]
    else:
        reach_lim = P.add("reach_limits", 2)  # r_min, r_max (penalty only)
    n_global = P.size
    # per-stage parameters, one column per knot: one-hot phase (3), door moving, reach on,
    # door free (a knot strictly inside the manipulation phase)
    n_sp = N_PHASES + 3
    P.add("stage", n_sp * (N + 1))

    R = list(wts.effort)
    if structure.drive == "omni":
        R = [R[0], wts.effort_omni_lateral, R[1], R[2]]
    R_dm = ca.DM(R)
    paper_clear = form.clearance == "paper"
    step_fn = model.exact_step if form.dynamics == "exact" else model.euler_step
    inf = math.inf

    def physical(xk: ca.SX) -> ca.SX:
        """[x, y, theta_base, theta_door] of a stage state."""
        return ca.vertcat(xk[:3], closed + swing * xk[3])

    def body_point(xp: ca.SX, offset: ca.SX) -> ca.SX:
        """A base-frame point at the base pose of ``xp``, in the world [m]."""
        c, sn = ca.cos(xp[2]), ca.sin(xp[2])
        return xp[:2] + ca.vertcat(c * offset[0] - sn * offset[1], sn * offset[0] + c * offset[1])

    def handle_of(xp: ca.SX) -> ca.SX:
        return hinge + handle_d * ca.vertcat(ca.cos(xp[3]), ca.sin(xp[3]))

    def handle_d_sq(xp: ca.SX) -> ca.SX:
        """Arm mount to handle, squared (paper eq. 4 with the mount for the base centre)."""
        diff = body_point(xp, mount) - handle_of(xp)
        return ca.dot(diff, diff)

    def clearance(xp: ca.SX) -> ca.SX:
        """Paper eq. 12 for each covering disc of the footprint: panel, walls, disc obstacles."""
        edge = hinge + seg_len * ca.vertcat(ca.cos(xp[3]), ca.sin(xp[3]))
        terms = []
        for offset in cover:
            p = body_point(xp, offset)
            terms.append(door_clearance(p, hinge, edge, clear_r, paper=paper_clear))
            for a, b in walls:
                terms.append(door_clearance(p, a, b, clear_r, paper=paper_clear))
            for c, r in discs:
                diff = p - c
                terms.append(ca.dot(diff, diff) - r**2)
        return ca.vertcat(*terms)

    def arm_terms(xp: ca.SX) -> tuple[ca.SX, ca.SX]:
        """The planar arm model while grasping: (clearance of the segment mount -> wrist to the
        jambs [m^2], the angle of mount -> grip point to the grasped face's normal, as
        on * (n.d - cos_max |d|) [m])."""
        normal = face * ca.vertcat(-ca.sin(xp[3]), ca.cos(xp[3]))
        m, h = body_point(xp, mount), handle_of(xp) + grip_off * normal  # the grip point
        d = m - h
        wrist = h + ARM_HAND_LENGTH * d / ca.sqrt(ca.dot(d, d) + 1e-6)
        jambs = [walls[0][1], walls[1][0]]  # the hinge-side and the far jamb
        gaps = [door_clearance(j, m, wrist, arm_clear) for j in jambs]
        side = arm_side[0] * (ca.dot(normal, d) - arm_side[1] * ca.sqrt(ca.dot(d, d) + 1e-6))
        return ca.vertcat(*gaps), side

    x, xn = ca.SX.sym("x", nx), ca.SX.sym("x_next", nx)
    u = ca.SX.sym("u", nu)
    pg = ca.vertcat(*P.syms[:-1])  # the scene's parameters
    ps = ca.SX.sym("p_stage", n_sp)  # this stage's parameters
    onehot, moving, reach_on = ps[:N_PHASES], ps[N_PHASES], ps[N_PHASES + 1]
    door_free = ps[N_PHASES + 2]
    # Phased, sigma has no variable bounds (except at the last knot under a quadratic terminal
    # cost, where it may end anywhere in [0, 1]): where the door is held the dynamics pin it to
    # 0 or 1, and a bound that can only hold with equality leaves an interior-point method no
    # interior (its multipliers blow up, every step needs refinement and regularisation: ~20 %
    # more time per iteration). Instead sigma = 0 at the start and 1 at the end are equality
    # rows and 0 <= sigma <= 1 is a row of the knots where the door moves ("door_range").
    sigma_rows = phased

    def stage(kind: str) -> tuple[StageRows, ca.SX]:
        """Rows and cost of a "first", "middle" or "last" stage."""
        rows, cost = StageRows(), ca.SX(0)
        xp = physical(x)
        if kind != "last":
            uk = u * u_max  # physical input
            rel = ca.dot(onehot, x[model.nx :]) if free_phases else 1.0  # step / (T / N)
            if phased:
                uk = ca.vertcat(uk[: nu - 1], moving * uk[nu - 1])  # the door is held
            dt = dt_nom * rel
            # ---- dynamics (gap closing, first in the stage's rows) ---------------------------
            nxt = step_fn(xp, uk, dt)
            x_next = ca.vertcat(nxt[:3], x[3] + dt * model.door_rate(uk) * inv_swing)
            if free_phases:
                x_next = ca.vertcat(x_next, x[model.nx :])
            rows.add("dynamics", xn - x_next, 0.0, 0.0)
        # ---- path constraints: depend on (x_k, u_k) only -------------------------------------
        if kind == "first":
            rows.add("start", x[:3] - start, 0.0, 0.0)
            if sigma_rows:
                rows.add("door_closed", x[3], 0.0, 0.0)
            if free_phases:  # duration <= T, costed
                total = ca.dot(counts, x[model.nx :])  # duration / (T / N)
                rows.add("duration", total, 0.0, float(N))
                cost += wts.time * dt_nom * total
        else:
            rows.add("clearance", clearance(xp), 0.0, inf)
            if box is not None:
                rows.add("bounds", ca.vertcat(x[0] - box[0], box[1] - x[0]), 0.0, inf)
                rows.add("bounds", ca.vertcat(x[1] - box[2], box[3] - x[1]), 0.0, inf)
        if phased:
            rows.add("reach", reach_on * (handle_d_sq(xp) - reach_mid) * reach_inv_half, -1, 1)
        if structure.arm and kind != "first":
            gaps, side = arm_terms(xp)
            rows.add("arm_clearance", reach_on * gaps, 0.0, inf)
            rows.add("arm_side", reach_on * side, 0.0, inf)
        if sigma_rows and kind == "middle":  # held, the row is 0: the middle of its range
            rows.add("door_range", door_free * (x[3] - 0.5), -0.5, 0.5)
        if kind == "last":
            if form.terminal == "quadratic":
                err = xp - goal
                cost += ca.dot(ca.DM(wts.terminal) * err, err)
            else:
                rows.add("goal", xp[:2] - goal[:2], -GOAL_BOX, GOAL_BOX)
                if sigma_rows:
                    rows.add("door_open", x[3] - 1.0, 0.0, 0.0)
                cost += wts.terminal_heading * (1.0 - ca.cos(xp[2] - goal[2]))
                miss = xp[:2] - goal[:2]
                cost += wts.terminal_position * ca.dot(miss, miss)
            return rows, cost
        if structure.drive == "omni":
            rows.add("speed", u[0] ** 2 + u[1] ** 2, -inf, 1.0)
        if form.midpoint_clearance:
            rows.add("clearance_mid", clearance(step_fn(xp, uk, 0.5 * dt)), 0.0, inf)
        # ---- cost: effort (the door rate is costed on every step, so it is 0 when held) ----
        u_cost = u * u_max
        cost += rel * ca.dot(R_dm * u_cost, u_cost)
        if form.reach == "penalty":
            cost += wts.manipulation * manipulation_penalty(
                handle_d_sq(xp),
                model.door_rate(uk),
                reach_lim[0],
                reach_lim[1],
                form.penalty_smoothing,
            )
        return rows, cost

    kinds = {k: stage(k) for k in ("first", "middle", "last")}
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
    door_rate_cols = np.zeros(N, dtype=int)
    for k in range(N + 1):
        rows = kinds[_stage_kind(k, N)][0]
        if rows.index("reach") >= 0:
            reach_rows[k] = len(g_names) + rows.index("reach")
        g_names += rows.names
        lbg += rows.lbg
        ubg += rows.ubg
        if k < N:
            door_rate_cols[k] = k * (nx + nu) + nx + nu - 1
    tau_cols = np.arange(model.nx, nx)  # empty unless the phase steps are free

    # ---- bounds on w: constants of the structure -------------------------------------------
    shortest = PHASE_DT_RANGE_TIME[0] if structure.objective == "time" else PHASE_DT_RANGE[0]
    x_lb = [-inf, -inf, -inf, 0.0] + [shortest] * (nx - model.nx)
    x_ub = [inf, inf, inf, 1.0] + [PHASE_DT_RANGE[1]] * (nx - model.nx)
    lbw, ubw = [], []
    for k in range(N + 1):
        lo, hi = list(x_lb), list(x_ub)
        if sigma_rows and (k < N or form.terminal == "constrained"):
            lo[3], hi[3] = -inf, inf  # rows instead (see sigma_rows)
        elif k == 0:
            lo[3] = hi[3] = 0.0  # the door starts closed
        elif k == N and form.terminal == "constrained":
            lo[3] = hi[3] = 1.0  # and ends open
        lbw += lo
        ubw += hi
        if k < N:
            lbw += [-1.0] * nu
            ubw += [1.0] * nu
    lbg_a, ubg_a = np.array(lbg, dtype=float), np.array(ubg, dtype=float)

    return Template(
        structure=structure,
        p=ca.vertcat(*P.syms),
        params=P,
        g_names=g_names,
        equality=list(lbg_a == ubg_a),
        nx=nx,
        nu=nu,
        reach_rows=reach_rows,
        door_rate_cols=door_rate_cols,
        tau_cols=tau_cols,
        lbw=np.array(lbw),
        ubw=np.array(ubw),
        lbg=lbg_a,
        ubg=ubg_a,
        stages=functions,
        n_global_params=n_global,
        n_stage_params=n_sp,
    )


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


def build_nlp(scene: Scene, guess: Guess, form: Formulation) -> NLP:
    """The NLP of ``scene`` in ``form``: the cached template plus this scene's numbers."""
    st = structure_of(scene, form)
    tp = template(st)
    robot, door = scene.robot, scene.door
    N, T = st.steps, scene.planner.duration
    phased = st.phased

    # ---- parameters ----------------------------------------------------------------------
    goal_heading = unwrap_near(
        scene.goal.heading,
        float(guess.states[-1, 2]) if form.guess != "straight" else scene.start.heading,
    )
    clear_r = robot.clearance_radius
    vmax, wmax, wdmax = robot.max_speed, robot.max_turn_rate, robot.max_door_rate
    limits = [vmax, wmax, wdmax] if robot.drive == "unicycle" else [vmax, vmax, wmax, wdmax]
    values: dict[str, object] = {
        "start": [scene.start.x, scene.start.y, scene.start.heading],
        "closed_angle": door.closed_angle,
        "swing": door.swing,
        "inv_swing": 1.0 / door.swing,
        "control_limits": limits,
        "dt_nominal": T / N,
        "hinge": door.hinge,
        "segment_length": door.handle_distance if form.door_segment == "handle" else door.width,
        "handle_distance": door.handle_distance,
        "clearance_radius": clear_r,
        "arm_mount": robot.arm_mount,
        "goal": [scene.goal.x, scene.goal.y, goal_heading, door.open_angle],
    }
    if st.bounded:
        (xlo, xhi), (ylo, yhi) = scene.bounds
        values["bounds"] = [xlo, xhi, ylo, yhi]
    for i, c in enumerate(robot.shape.cover.centers):
        values[f"cover{i}"] = c
    if st.arm:
        values["arm_clearance"] = robot.arm_radius + ARM_MARGIN
        values["handle_offset"] = door.handle_offset
        push = scene.door_type == "push"
        values["arm_side"] = [1.0 if push else 0.0, math.cos(ARM_FACE_ANGLE)]
        values["face_sign"] = float(scene.start_side)
    for i, (a, b) in enumerate(scene.wall_segments):
        values[f"wall{i}_a"], values[f"wall{i}_b"] = a, b
    for i, o in enumerate(scene.obstacles):
        values[f"disc{i}_c"], values[f"disc{i}_r"] = o.center, clear_r + o.radius
    moving = np.ones(N, dtype=bool)
    if phased:
        counts = np.array(guess.phases, dtype=int)
        phase_of_step = np.repeat(np.arange(N_PHASES), counts)
        onehot = np.eye(N_PHASES)[phase_of_step]
        values["phase_counts"] = counts.astype(float)
        k0 = guess.phases[0]
        manip_knots = np.arange(k0, k0 + guess.phases[1] + 1)
        manip = np.zeros(N + 1, dtype=bool)
        manip[manip_knots] = True
        moving = manip[:-1] & manip[1:]  # the door is held outside the manipulation phase
        stage = np.zeros((N + 1, tp.n_stage_params))  # one row per knot
        stage[:N, :N_PHASES] = onehot
        stage[:N, N_PHASES] = moving
        stage[:, N_PHASES + 1] = manip
        stage[1:N, N_PHASES + 2] = moving[:-1] & moving[1:]  # both steps around the knot move
        values["stage"] = stage
        margin = min(REACH_MARGIN, 0.25 * (robot.r_max - robot.r_min))
        lo2, hi2 = (robot.r_min + margin) ** 2, (robot.r_max - margin) ** 2
        values["reach_mid"] = 0.5 * (lo2 + hi2)
        values["reach_inv_half"] = 2.0 / (hi2 - lo2)
    else:
        phase_of_step = np.zeros(N, dtype=int)
        values["reach_limits"] = [robot.r_min, robot.r_max]
        values["stage"] = np.zeros((N + 1, tp.n_stage_params))
        manip_knots = np.zeros(0, dtype=int)
    p = tp.params.pack(values)  # type: ignore[arg-type]

    # ---- initial guess in the scaled variables --------------------------------------------
    sigma = np.clip((guess.states[:, 3] - door.closed_angle) / door.swing, 0.0, 1.0)
    states = np.ones((N + 1, tp.nx))  # the phase steps tau (if any) start at T / N
    states[:, :3], states[:, 3] = guess.states[:, :3], sigma
    controls = np.clip(guess.controls / limits, -1.0, 1.0)
    w0 = np.concatenate([np.hstack([states[:N], controls]).ravel(), states[N]])
    w0[tp.door_rate_cols[~moving]] = 0.0

    return NLP(
        template=tp,
        p=p,
        lbw=tp.lbw.copy(),
        ubw=tp.ubw.copy(),
        lbg=tp.lbg.copy(),
        ubg=tp.ubg.copy(),
        w0=w0,
        phase_of_step=phase_of_step,
        fixed_dt=T / N,
        reach_knots=manip_knots,
        door_moving=moving,
        closed_angle=door.closed_angle,
        swing=door.swing,
        control_limits=np.array(limits),
    )
