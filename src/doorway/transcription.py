"""Multiple-shooting transcription of the door NLP: declared once per structure, filled per scene.

The symbolic NLP depends only on a :class:`Structure` (formulation, drive, steps, number of disc
obstacles). Everything that differs between scenes of one structure — hinge, door size, walls,
obstacles, goal, horizon, where the manipulation phase lies — is a *parameter* ``p`` or a bound
(``lbw/ubw``, ``lbg/ubg``), so :func:`template` builds the CasADi expressions once and
:func:`build_nlp` only computes numbers. A solver built from a template is reused across scenes
(see :mod:`doorway.solvers`).

Layout, stage by stage (what a structure-exploiting solver such as Fatrop expects)::

    w = [x_0, u_0, x_1, u_1, ..., u_{N-1}, x_N]
    g = [dyn_0, path_0, dyn_1, path_1, ..., dyn_{N-1}, path_{N-1}, path_N]

``dyn_k = x_{k+1} - F(x_k, u_k)`` closes the gap to the next stage and ``path_k`` depends on
``(x_k, u_k)`` only. In the robust
formulation the three phase step lengths (approach, manipulate, exit) are carried as constant
states ``tau`` (``tau_{k+1} = tau_k``), the standard way to give a stage-wise solver a global
variable; step k uses ``dt_k = e_k . tau_k`` with the one-hot phase ``e_k`` a parameter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import casadi as ca
import numpy as np

from .constraints import door_clearance, manipulation_penalty
from .formulation import (
    GOAL_BOX,
    PHASE_DT_RANGE,
    PHASE_DT_RANGE_TIME,
    REACH_MARGIN,
    Formulation,
)
from .initial_guess import Guess, unwrap_near
from .model import CoupledModel
from .scene import Scene

N_PHASES = 3  # approach, manipulate, exit


@dataclass(frozen=True)
class Structure:
    """What fixes the shape of the NLP; scenes with equal structures share one solver."""

    formulation: Formulation
    drive: str  # "unicycle" or "omni"
    steps: int  # N
    obstacles: int  # number of disc obstacles
    objective: str = "effort"  # "effort" (duration fixed to T) or "time" (duration <= T, costed)

    @property
    def phased(self) -> bool:
        return self.formulation.reach == "phases"


def structure_of(scene: Scene, form: Formulation) -> Structure:
    return Structure(
        form, scene.robot.drive, scene.planner.steps, len(scene.obstacles), scene.planner.objective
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
    w: ca.SX
    p: ca.SX
    f: ca.SX
    g: ca.SX
    params: _Params
    g_names: list[str]
    equality: list[bool]  # per row of g: an equality constraint
    nx: int  # stage state size (4, plus the phase steps when phased)
    nu: int
    reach_rows: np.ndarray  # row of g of the reach constraint at knot k, (N+1,), -1 if none
    door_rate_cols: np.ndarray  # index in w of omega_door of step k, (N,)
    tau_cols: np.ndarray  # index in w of the phase steps at knot 0, (3,) or empty

    @property
    def n_steps(self) -> int:
        return self.structure.steps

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
    fixed_dt: float  # [s] step when not phased
    reach_knots: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))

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
        n = tp.n_steps
        states = np.array([wopt[tp.state_cols(k)][:4] for k in range(n + 1)])
        controls = np.array([wopt[tp.control_cols(k)] for k in range(n)])
        if tp.structure.phased:
            step = wopt[tp.tau_cols][self.phase_of_step]
        else:
            step = np.full(n, self.fixed_dt)
        t = np.concatenate([[0.0], np.cumsum(step)])
        return t, states, controls


@lru_cache(maxsize=64)
def template(structure: Structure) -> Template:
    """Declare the paper's NLP (eqs. 11-15) for one structure, scene data as parameters."""
    form, N = structure.formulation, structure.steps
    model = CoupledModel(structure.drive)
    nu = model.nu
    phased = structure.phased
    nx = model.nx + (N_PHASES if phased else 0)
    wts = form.weights
    P = _Params()
    hinge = P.add("hinge", 2)
    seg_len = P.add("segment_length", 1)  # hinge -> handle (paper) or hinge -> free edge
    handle_d = P.add("handle_distance", 1)
    clear_r = P.add("clearance_radius", 1)  # R_base + d_s
    walls = [(P.add(f"wall{i}_a", 2), P.add(f"wall{i}_b", 2)) for i in range(2)]
    discs = [(P.add(f"disc{i}_c", 2), P.add(f"disc{i}_r", 1)) for i in range(structure.obstacles)]
    goal = P.add("goal", 4)  # x, y, heading (unwrapped), open door angle
    inv_dt_nom = P.add("inv_dt_nominal", 1)  # N / T
    if phased:
        onehot = P.add("phase_onehot", N * N_PHASES)
        counts = P.add("phase_counts", N_PHASES)
    else:
        fixed_dt = P.add("dt", 1)
        reach_lim = P.add("reach_limits", 2)  # r_min, r_max (penalty only)

    R = list(wts.effort)
    if structure.drive == "omni":
        R = [R[0], wts.effort_omni_lateral, R[1], R[2]]
    R_dm = ca.DM(R)
    paper_clear = form.clearance == "paper"
    step_fn = model.exact_step if form.dynamics == "exact" else model.euler_step

    def handle_d_sq(xk: ca.SX) -> ca.SX:
        diff = xk[:2] - (hinge + handle_d * ca.vertcat(ca.cos(xk[3]), ca.sin(xk[3])))
        return ca.dot(diff, diff)

    def clearance(xk: ca.SX) -> ca.SX:
        p = xk[:2]
        edge = hinge + seg_len * ca.vertcat(ca.cos(xk[3]), ca.sin(xk[3]))
        terms = [door_clearance(p, hinge, edge, clear_r, paper=paper_clear)]
        for a, b in walls:
            terms.append(door_clearance(p, a, b, clear_r, paper=paper_clear))
        for c, r in discs:
            diff = p - c
            terms.append(ca.dot(diff, diff) - r**2)
        return ca.vertcat(*terms)

    w: list[ca.SX] = []
    g: list[ca.SX] = []
    g_names: list[str] = []
    equality: list[bool] = []
    reach_rows = np.full(N + 1, -1, dtype=int)
    door_rate_cols = np.zeros(N, dtype=int)
    n_g = 0
    n_w = 0

    def con(name: str, expr: ca.SX, eq: bool) -> None:
        nonlocal n_g
        g.append(expr)
        g_names.extend([name] * expr.numel())
        equality.extend([eq] * expr.numel())
        n_g += expr.numel()

    cost: ca.SX = ca.SX(0)
    xs = [ca.SX.sym(f"x{k}", nx) for k in range(N + 1)]
    us = [ca.SX.sym(f"u{k}", nu) for k in range(N)]
    tau_cols = np.arange(model.nx, nx) if phased else np.zeros(0, dtype=int)
    for k in range(N + 1):
        w.append(xs[k])
        n_w += nx
        if k < N:
            w.append(us[k])
            door_rate_cols[k] = n_w + nu - 1
            n_w += nu
    for k in range(N + 1):
        xk = xs[k]
        if k < N:
            uk = us[k]
            if phased:
                dt = ca.dot(onehot[k * N_PHASES : (k + 1) * N_PHASES], xk[model.nx :])
            else:
                dt = fixed_dt
            # ---- dynamics of stage k (gap closing, first in the stage's rows) --------------
            x_next = step_fn(xk[:4], uk, dt)
            if phased:
                x_next = ca.vertcat(x_next, xk[model.nx :])
            con("dynamics", xs[k + 1] - x_next, True)
        # ---- path constraints of stage k: depend on (x_k, u_k) only ----------------------
        if k == 0 and phased:
            total = ca.dot(counts, xk[model.nx :])
            con("duration", total, structure.objective != "time")
            if structure.objective == "time":
                cost += wts.time * total
        if k > 0:
            con("clearance", clearance(xk), False)
        if phased:
            reach_rows[k] = n_g
            con("reach", handle_d_sq(xk), False)
        if k == N:
            break
        if structure.drive == "omni":
            con("speed", uk[0] ** 2 + uk[1] ** 2, False)
        if form.midpoint_clearance:
            con("clearance_mid", clearance(step_fn(xk[:4], uk, 0.5 * dt)), False)
        # ---- cost of stage k -------------------------------------------------------------
        cost += dt * inv_dt_nom * ca.dot(R_dm * uk, uk)
        if form.reach == "penalty":
            cost += wts.manipulation * manipulation_penalty(
                handle_d_sq(xk),
                model.door_rate(uk),
                reach_lim[0],
                reach_lim[1],
                form.penalty_smoothing,
            )
        if k > 0 and wts.smoothness:
            du = uk - us[k - 1]
            cost += wts.smoothness * ca.dot(du, du)

    xN = xs[N]
    if form.terminal == "quadratic":
        err = xN[:4] - goal
        cost += ca.dot(ca.DM(wts.terminal) * err, err)
    else:
        cost += wts.terminal_heading * (1.0 - ca.cos(xN[2] - goal[2]))
        miss = xN[:2] - goal[:2]
        cost += wts.terminal_position * ca.dot(miss, miss)

    return Template(
        structure=structure,
        w=ca.vertcat(*w),
        p=ca.vertcat(*P.syms),
        f=cost,
        g=ca.vertcat(*g),
        params=P,
        g_names=g_names,
        equality=equality,
        nx=nx,
        nu=nu,
        reach_rows=reach_rows,
        door_rate_cols=door_rate_cols,
        tau_cols=tau_cols,
    )


def build_nlp(scene: Scene, guess: Guess, form: Formulation) -> NLP:
    """The NLP of ``scene`` in ``form``: the cached template plus this scene's numbers."""
    st = structure_of(scene, form)
    tp = template(st)
    robot, door = scene.robot, scene.door
    N, T = st.steps, scene.planner.duration
    phased = st.phased
    inf = math.inf

    # ---- parameters ----------------------------------------------------------------------
    goal_heading = unwrap_near(
        scene.goal.heading,
        float(guess.states[-1, 2]) if form.guess != "straight" else scene.start.heading,
    )
    clear_r = robot.radius + robot.safety_margin
    values: dict[str, object] = {
        "hinge": door.hinge,
        "segment_length": door.handle_distance if form.door_segment == "handle" else door.width,
        "handle_distance": door.handle_distance,
        "clearance_radius": clear_r,
        "goal": [scene.goal.x, scene.goal.y, goal_heading, door.open_angle],
        "inv_dt_nominal": N / T,
    }
    for i, (a, b) in enumerate(scene.wall_segments):
        values[f"wall{i}_a"], values[f"wall{i}_b"] = a, b
    for i, o in enumerate(scene.obstacles):
        values[f"disc{i}_c"], values[f"disc{i}_r"] = o.center, clear_r + o.radius
    if phased:
        counts = np.array(guess.phases, dtype=int)
        phase_of_step = np.repeat(np.arange(N_PHASES), counts)
        values["phase_onehot"] = np.eye(N_PHASES)[phase_of_step].ravel()
        values["phase_counts"] = counts.astype(float)
        k0 = guess.phases[0]
        manip_knots = np.arange(k0, k0 + guess.phases[1] + 1)
    else:
        phase_of_step = np.zeros(N, dtype=int)
        values["dt"] = T / N
        values["reach_limits"] = [robot.r_min, robot.r_max]
        manip_knots = np.zeros(0, dtype=int)
    p = tp.params.pack(values)  # type: ignore[arg-type]

    # ---- bounds on w -----------------------------------------------------------------------
    (xlo, xhi), (ylo, yhi) = scene.bounds if scene.bounds else ((-inf, inf), (-inf, inf))
    dlo, dhi = door.angle_range
    x_lb = [xlo, ylo, -inf, dlo]
    x_ub = [xhi, yhi, inf, dhi]
    dt_nom = T / N
    if phased:
        shortest = PHASE_DT_RANGE_TIME[0] if st.objective == "time" else PHASE_DT_RANGE[0]
        x_lb += [shortest * dt_nom] * N_PHASES
        x_ub += [PHASE_DT_RANGE[1] * dt_nom] * N_PHASES
    vmax, wmax, wdmax = robot.max_speed, robot.max_turn_rate, robot.max_door_rate
    if robot.drive == "unicycle":
        u_lb, u_ub = [-vmax, -wmax, -wdmax], [vmax, wmax, wdmax]
    else:
        u_lb, u_ub = [-vmax, -vmax, -wmax, -wdmax], [vmax, vmax, wmax, wdmax]
    start = [scene.start.x, scene.start.y, scene.start.heading, door.closed_angle]
    lbw = np.empty(tp.w.numel())
    ubw = np.empty_like(lbw)
    w0 = np.empty_like(lbw)
    tau0 = [dt_nom] * N_PHASES if phased else []
    for k in range(N + 1):
        cols = tp.state_cols(k)
        lo, hi = list(x_lb), list(x_ub)
        if k == 0:
            lo[:4] = hi[:4] = start
        elif k == N and form.terminal == "constrained":
            g0 = values["goal"]
            lo[:4] = [max(g0[0] - GOAL_BOX, xlo), max(g0[1] - GOAL_BOX, ylo), -inf, door.open_angle]
            hi[:4] = [min(g0[0] + GOAL_BOX, xhi), min(g0[1] + GOAL_BOX, yhi), inf, door.open_angle]
        lbw[cols], ubw[cols] = lo, hi
        w0[cols] = np.concatenate([guess.states[k], tau0])
        if k < N:
            cols = tp.control_cols(k)
            lo_u, hi_u = list(u_lb), list(u_ub)
            lbw[cols], ubw[cols] = lo_u, hi_u
            w0[cols] = np.clip(guess.controls[k], lo_u, hi_u)
    if phased:
        manip = np.zeros(N + 1, dtype=bool)
        manip[manip_knots] = True
        still = ~(manip[:-1] & manip[1:])  # the door is held outside the manipulation phase
        lbw[tp.door_rate_cols[still]] = 0.0
        ubw[tp.door_rate_cols[still]] = 0.0
        w0[tp.door_rate_cols[still]] = 0.0

    # ---- bounds on g -----------------------------------------------------------------------
    names = np.array(tp.g_names)
    lbg = np.where(np.array(tp.equality), 0.0, 0.0)
    ubg = np.where(np.array(tp.equality), 0.0, inf)
    if robot.drive == "omni":
        speed = names == "speed"
        lbg[speed], ubg[speed] = -inf, vmax**2
    if phased:
        lbg[names == "duration"] = 0.0 if st.objective == "time" else T
        ubg[names == "duration"] = T
        rows = tp.reach_rows
        lbg[rows], ubg[rows] = -inf, inf
        margin = min(REACH_MARGIN, 0.25 * (robot.r_max - robot.r_min))
        lbg[rows[manip_knots]] = (robot.r_min + margin) ** 2
        ubg[rows[manip_knots]] = (robot.r_max - margin) ** 2

    return NLP(
        template=tp,
        p=p,
        lbw=lbw,
        ubw=ubw,
        lbg=lbg,
        ubg=ubg,
        w0=w0,
        phase_of_step=phase_of_step,
        fixed_dt=T / N,
        reach_knots=manip_knots,
    )
