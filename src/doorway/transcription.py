"""Multiple-shooting transcription of the door NLP, laid out stage by stage.

Decision vector: ``[dt_phase (robust only), x_0, u_0, x_1, u_1, ..., u_{N-1}, x_N]``; every
constraint of stage k is emitted right after stage k's dynamics. The stage blocks are in the order
a structure-exploiting solver such as Fatrop wants; the three phase steps in front are global
variables, which such a solver would need carried as constant states (not done yet: IPOPT is the
only backend in :mod:`doorway.solvers`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .constraints import disc_clearance, door_clearance, handle_distance_sq, manipulation_penalty
from .formulation import GOAL_BOX, PHASE_DT_RANGE, Formulation
from .initial_guess import Guess, unwrap_near
from .model import CoupledModel
from .scene import Scene


@dataclass
class NLP:
    """An NLP ready for ``nlpsol``: ``min f(w) s.t. lbg <= g(w) <= ubg, lbw <= w <= ubw``."""

    w: ca.SX
    f: ca.SX
    g: ca.SX
    lbw: np.ndarray
    ubw: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    w0: np.ndarray
    n_steps: int
    nx: int
    nu: int
    n_dt: int  # number of phase-duration variables at the front of w
    phase_of_step: np.ndarray  # (N,) index into the dt variables (robust), zeros otherwise
    fixed_dt: float  # [s] step when n_dt == 0
    g_names: list[str] = field(default_factory=list)

    def unpack(self, wopt: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t (N+1), states (N+1, 4), controls (N, nu)) from a solution vector."""
        wopt = np.asarray(wopt, dtype=float).ravel()
        dts = wopt[: self.n_dt]
        body = wopt[self.n_dt :]
        stride = self.nx + self.nu
        states = np.empty((self.n_steps + 1, self.nx))
        controls = np.empty((self.n_steps, self.nu))
        for k in range(self.n_steps):
            states[k] = body[k * stride : k * stride + self.nx]
            controls[k] = body[k * stride + self.nx : (k + 1) * stride]
        states[-1] = body[self.n_steps * stride :]
        step = dts[self.phase_of_step] if self.n_dt else np.full(self.n_steps, self.fixed_dt)
        t = np.concatenate([[0.0], np.cumsum(step)])
        return t, states, controls


class _Builder:
    """Collects variables and constraints in stage order."""

    def __init__(self) -> None:
        self.w: list[ca.SX] = []
        self.lbw: list[float] = []
        self.ubw: list[float] = []
        self.w0: list[float] = []
        self.g: list[ca.SX] = []
        self.lbg: list[float] = []
        self.ubg: list[float] = []
        self.g_names: list[str] = []

    def var(self, name: str, n: int, lb, ub, x0) -> ca.SX:
        v = ca.SX.sym(name, n)
        self.w.append(v)
        self.lbw.extend(np.broadcast_to(np.asarray(lb, dtype=float), (n,)).tolist())
        self.ubw.extend(np.broadcast_to(np.asarray(ub, dtype=float), (n,)).tolist())
        self.w0.extend(np.broadcast_to(np.asarray(x0, dtype=float), (n,)).tolist())
        return v

    def con(self, name: str, expr: ca.SX, lb, ub) -> None:
        n = expr.numel()
        self.g.append(expr)
        self.lbg.extend(np.broadcast_to(np.asarray(lb, dtype=float), (n,)).tolist())
        self.ubg.extend(np.broadcast_to(np.asarray(ub, dtype=float), (n,)).tolist())
        self.g_names.extend([name] * n)


def build_nlp(scene: Scene, guess: Guess, form: Formulation) -> NLP:
    """Declare the paper's NLP (eq. 11-15) for ``scene`` in formulation ``form``."""
    robot, door = scene.robot, scene.door
    model = CoupledModel(robot.drive)
    nx, nu, N = model.nx, model.nu, scene.planner.steps
    T = scene.planner.duration
    wts = form.weights
    b = _Builder()

    # ---- phase durations (robust: approach / manipulate / exit each has its own step) ------
    phased = form.reach == "phases"
    if phased:
        counts = np.array(guess.phases)
        phase_of_step = np.repeat(np.arange(3), counts)
        dt_nom = T / N
        dts = b.var("dt", 3, PHASE_DT_RANGE[0] * dt_nom, PHASE_DT_RANGE[1] * dt_nom, dt_nom)
        b.con("duration", ca.dot(ca.DM(counts.astype(float)), dts), T, T)
        step_dt = [dts[int(p)] for p in phase_of_step]
        n_dt = 3
    else:
        phase_of_step = np.zeros(N, dtype=int)
        step_dt = [T / N] * N
        n_dt = 0
    manip_knots = set()
    if phased:
        k0 = guess.phases[0]
        manip_knots = set(range(k0, k0 + guess.phases[1] + 1))

    # ---- bounds --------------------------------------------------------------------------
    inf = math.inf
    (xlo, xhi), (ylo, yhi) = scene.bounds if scene.bounds else ((-inf, inf), (-inf, inf))
    dlo, dhi = door.angle_range
    x_lb = [xlo, ylo, -inf, dlo]
    x_ub = [xhi, yhi, inf, dhi]
    vmax, wmax, wdmax = robot.max_speed, robot.max_turn_rate, robot.max_door_rate
    if robot.drive == "unicycle":
        u_lb, u_ub = [-vmax, -wmax, -wdmax], [vmax, wmax, wdmax]
    else:
        u_lb, u_ub = [-vmax, -vmax, -wmax, -wdmax], [vmax, vmax, wmax, wdmax]
    R = list(wts.effort)
    if robot.drive == "omni":
        R = [R[0], wts.effort_omni_lateral, R[1], R[2]]
    R_dm = ca.DM(R)

    start = [scene.start.x, scene.start.y, scene.start.heading, door.closed_angle]
    goal_heading = unwrap_near(
        scene.goal.heading,
        float(guess.states[-1, 2]) if form.guess != "straight" else scene.start.heading,
    )
    goal = [scene.goal.x, scene.goal.y, goal_heading, door.open_angle]

    clear_r = robot.radius + robot.safety_margin
    paper_clear = form.clearance == "paper"
    seg_len = door.handle_distance if form.door_segment == "handle" else door.width
    hinge = ca.DM(door.hinge)

    def clearance(name: str, xk: ca.SX) -> None:
        p = xk[:2]
        edge = hinge + seg_len * ca.vertcat(ca.cos(xk[3]), ca.sin(xk[3]))
        terms = [door_clearance(p, hinge, edge, clear_r, paper=paper_clear)]
        for a, bb in scene.wall_segments:
            terms.append(door_clearance(p, ca.DM(a), ca.DM(bb), clear_r, paper=paper_clear))
        for o in scene.obstacles:
            terms.append(disc_clearance(p, o.center, clear_r + o.radius))
        b.con(name, ca.vertcat(*terms), 0.0, inf)

    step = model.exact_step if form.dynamics == "exact" else model.euler_step
    cost = 0
    xk = b.var("x0", nx, start, start, guess.states[0])
    u_prev = None
    for k in range(N):
        lb_u, ub_u = list(u_lb), list(u_ub)
        if phased and not (k in manip_knots and k + 1 in manip_knots):
            lb_u[-1] = ub_u[-1] = 0.0  # door held still outside the manipulation phase
        uk = b.var(f"u{k}", nu, lb_u, ub_u, np.clip(guess.controls[k], lb_u, ub_u))
        dt = step_dt[k]
        cost += dt / (T / N) * ca.dot(R_dm * uk, uk)
        if form.reach == "penalty":
            d_sq = handle_distance_sq(xk[:2], xk[3], door)
            cost += wts.manipulation * manipulation_penalty(
                d_sq, model.door_rate(uk), robot.r_min, robot.r_max, form.penalty_smoothing
            )
        if u_prev is not None and wts.smoothness:
            du = uk - u_prev
            cost += wts.smoothness * ca.dot(du, du)
        if robot.drive == "omni":
            b.con("speed", uk[0] ** 2 + uk[1] ** 2, -inf, vmax**2)
        if form.midpoint_clearance:
            clearance("clearance_mid", step(xk, uk, 0.5 * dt))
        x_next = step(xk, uk, dt)
        last = k == N - 1
        if last and form.terminal == "constrained":
            lb_x = [goal[0] - GOAL_BOX, goal[1] - GOAL_BOX, -inf, door.open_angle]
            ub_x = [goal[0] + GOAL_BOX, goal[1] + GOAL_BOX, inf, door.open_angle]
            lb_x = np.maximum(lb_x, x_lb).tolist()
            ub_x = np.minimum(ub_x, x_ub).tolist()
        else:
            lb_x, ub_x = x_lb, x_ub
        xn = b.var(f"x{k + 1}", nx, lb_x, ub_x, guess.states[k + 1])
        b.con("dynamics", xn - x_next, 0.0, 0.0)
        clearance("clearance", xn)
        if k + 1 in manip_knots:
            b.con("reach", handle_distance_sq(xn[:2], xn[3], door), robot.r_min**2, robot.r_max**2)
        xk, u_prev = xn, uk
    if form.terminal == "quadratic":
        err = xk - ca.DM(goal)
        cost += ca.dot(ca.DM(wts.terminal) * err, err)
    else:
        cost += wts.terminal_heading * (1.0 - ca.cos(xk[2] - goal_heading))
        miss = xk[:2] - ca.DM(goal[:2])
        cost += wts.terminal_position * ca.dot(miss, miss)

    return NLP(
        w=ca.vertcat(*b.w),
        f=cost,
        g=ca.vertcat(*b.g),
        lbw=np.array(b.lbw),
        ubw=np.array(b.ubw),
        lbg=np.array(b.lbg),
        ubg=np.array(b.ubg),
        w0=np.array(b.w0),
        n_steps=N,
        nx=nx,
        nu=nu,
        n_dt=n_dt,
        phase_of_step=phase_of_step,
        fixed_dt=T / N,
        g_names=b.g_names,
    )
