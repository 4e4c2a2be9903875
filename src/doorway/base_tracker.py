"""Base tracker: a nonlinear MPC that makes the mobile base follow a plan (paper, execution).

At each control tick the tracker solves, from the measured pose, a short optimal-control problem
on the base kinematics (unicycle, or omni with body-frame velocities) over ``horizon`` steps of
``1/rate_hz``; the reference is the plan's base motion sampled at ``t + k dt`` and the plan's
controls serve as feed-forward. The first input of the solution is returned. See docs/tracking.md
for the formulation and the weights.

The problem is built once in ``__init__`` (reference, measured state and previous input enter as
parameters or bounds) and warm-started from the previous solution shifted by one step. Backends:

- ``"fatrop"``: multiple shooting, stage-wise layout, Fatrop with ``structure_detection="auto"``.
- ``"ipopt"``: the same NLP, IPOPT (SX, expanded).
- ``"rti"``: real-time iteration: single shooting, one Gauss-Newton QP per tick (qrqp).
"""

from __future__ import annotations

import hashlib
import math
import os
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from . import cache
from .exceptions import DoorwayError
from .kinematics import arc_displacement
from .plan import Plan
from .planning.codegen import compiler
from .planning.model import CoupledModel
from .scene import Scene
from .tracker import TrackerInfo

Array = NDArray[np.float64]

TRACKER_SOLVERS = ("fatrop", "ipopt", "rti")
BASE_INPUT_NAMES: dict[str, tuple[str, ...]] = {
    "unicycle": ("v", "omega_base"),
    "omni": ("vx", "vy", "omega_base"),
}
NX_POSE = 3  # [-] x, y, theta
MU_INIT_COLD = 0.1  # [-] barrier parameter to start from when there is no previous solution
MU_INIT_WARM = 1e-3  # [-] and from the shifted previous solution (fewer iterations)
FEASIBILITY_TOL = 1e-6  # [m, rad or (m/s)^2] largest constraint violation of a successful solve
_CFLAGS = "-O2"  # flags for compiled (jit) tracker functions
_FATROP_STOPPED = "1"  # Fatrop's return flag for both max_iter and an acceptable point
_FATROP_FLAGS = {"0": "Success", "1": "MaxIterExceeded", "2": "StopAtTinyStep"}  # readable names


class TrackerError(DoorwayError):
    """Bad tracker settings or a plan the tracker cannot follow."""


class TrackerCompileError(TrackerError):
    """``TrackerSettings.jit = True`` and no C compiler, or its compile failed."""


@dataclass(frozen=True)
class TrackerSettings:
    """How the base NMPC is set up. Weights make every cost term dimensionless."""

    rate_hz: float = 20.0  # [Hz] control rate; one NMPC step lasts dt = 1/rate_hz
    horizon: int = 20  # [steps] prediction horizon H
    solver: str = "fatrop"  # one of TRACKER_SOLVERS
    max_speed: float = 0.6  # [m/s] |v| (unicycle) or |(vx, vy)| (omni); example scenes' [robot]
    max_turn_rate: float = 1.0  # [rad/s] |omega|; example scenes' [robot]
    w_position: float = 200.0  # [1/m^2] on |p_k - p_ref,k|^2, stages 1..H
    w_heading: float = 20.0  # [1/rad^2] on 2 (1 - cos(theta_k - theta_ref,k)) ~ heading error^2
    w_terminal: float = 5.0  # [-] multiplies the position and heading weights at stage H
    w_speed: float = 1.0  # [s^2/m^2] on (v - v_ref)^2 (and (vy - vy_ref)^2 for omni)
    w_turn: float = 0.5  # [s^2/rad^2] on (omega - omega_ref)^2
    w_speed_rate: float = 2.0  # [s^2/m^2] on the speed change per step (v_k - v_{k-1})^2
    w_turn_rate: float = 1.0  # [s^2/rad^2] on the turn-rate change per step
    max_iterations: int = 50  # [-] NLP iterations per tick (fatrop, ipopt)
    rti_iterations: int = 1  # [-] Gauss-Newton QPs per tick for "rti" (1 = real-time iteration)
    jit: bool = False  # compile with the system C compiler: rti cached on disk, NLP per build

    def __post_init__(self) -> None:
        def bad(key: str, value: Any, why: str) -> None:
            raise TrackerError(f"TrackerSettings.{key} = {value!r}: {why}")

        for key in ("rate_hz", "max_speed", "max_turn_rate"):
            value = getattr(self, key)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                bad(key, value, "must be a finite number > 0")
        for key in ("w_position", "w_heading", "w_terminal", "w_speed", "w_turn"):
            value = getattr(self, key)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                bad(key, value, "must be a finite number >= 0")
        for key in ("w_speed_rate", "w_turn_rate"):
            value = getattr(self, key)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                bad(key, value, "must be a finite number >= 0")
        if isinstance(self.horizon, bool) or not isinstance(self.horizon, int) or self.horizon < 2:
            bad("horizon", self.horizon, "must be an integer >= 2 steps")
        for key in ("max_iterations", "rti_iterations"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                bad(key, value, "must be an integer >= 1")
        if self.solver not in TRACKER_SOLVERS:
            bad("solver", self.solver, f"choose one of {', '.join(TRACKER_SOLVERS)}")
        if self.solver == "fatrop" and not ca.has_nlpsol("fatrop"):
            bad("solver", self.solver, "this CasADi build has no Fatrop; use 'ipopt' or 'rti'")

    @property
    def dt(self) -> float:
        """[s] NMPC step."""
        return 1.0 / self.rate_hz

    @classmethod
    def from_scene(cls, scene: Scene, **overrides: Any) -> TrackerSettings:
        """Settings whose input bounds are the scene's robot limits (``overrides`` win)."""
        limits = {"max_speed": scene.robot.max_speed, "max_turn_rate": scene.robot.max_turn_rate}
        return cls(**{**limits, **overrides})


def base_inputs(plan: Plan) -> Array:
    """(N, nu) plan base inputs: (v, omega) or (vx, vy, omega) per interval."""
    return np.column_stack([plan.controls[k] for k in BASE_INPUT_NAMES[plan.drive]])


def reference(plan: Plan, times: Array) -> tuple[Array, Array]:
    """Plan base pose (n, 3) and base input (n, nu) at ``times`` [s] (exact arcs between knots).

    Before t = 0 the pose is the first knot, after the end the last knot; there the reference
    input is zero (the plan stands still).
    """
    times = np.atleast_1d(np.asarray(times, dtype=float))
    n = plan.n_steps
    k = np.clip(np.searchsorted(plan.t, times, side="right") - 1, 0, n - 1)
    tau = np.clip(times - plan.t[k], 0.0, plan.t[k + 1] - plan.t[k])
    vf, vl = plan.body_velocity
    om = plan.controls["omega_base"]
    dx, dy = arc_displacement(plan.theta_base[k], om[k], vf[k], vl[k], tau)
    pose = np.column_stack([plan.x[k] + dx, plan.y[k] + dy, plan.theta_base[k] + om[k] * tau])
    inputs = base_inputs(plan)[k]
    outside = (times < plan.t[0]) | (times >= plan.t[-1])
    inputs[outside] = 0.0
    pose[times < plan.t[0]] = [plan.x[0], plan.y[0], plan.theta_base[0]]
    return pose, inputs


def base_step(drive: str, pose: Sequence[float], u: Sequence[float], dt: float) -> Array:
    """``pose_next`` (x [m], y [m], theta [rad]) after ``dt`` [s] of constant base input ``u``
    (the ``drive``'s, :data:`BASE_INPUT_NAMES`): :func:`base_step_function` in numbers, for
    the warm start's shift, where a CasADi call from Python would cost ten times the step."""
    vf, vl, om = (u[0], 0.0, u[1]) if drive == "unicycle" else (u[0], u[1], u[2])
    dx, dy = arc_displacement(pose[2], om, vf, vl, dt)
    return np.array([pose[0] + dx, pose[1] + dy, pose[2] + om * dt], dtype=float)


def base_step_function(drive: str) -> ca.Function:
    """``F(pose, u, dt) -> pose_next``: exact arc under constant base input (as the planner's
    model, :mod:`doorway.planning.model`)."""
    model = CoupledModel(drive)
    nu = len(BASE_INPUT_NAMES[drive])
    x, u, dt = ca.SX.sym("pose", NX_POSE), ca.SX.sym("u", nu), ca.SX.sym("dt")
    nxt = model.exact_step(ca.vertcat(x, 0.0), ca.vertcat(u, 0.0), dt)[:NX_POSE]
    return ca.Function("base_step", [x, u, dt], [nxt], ["pose", "u", "dt"], ["pose_next"])


def jit_cache_dir() -> Path:
    """Where compiled tracker functions live: the one cache of :mod:`doorway.cache`."""
    return cache.cache_dir()


def compiled(fn: ca.Function) -> ca.Function:
    """``fn`` as C compiled by the system compiler, once per distinct generated source.

    The shared library is named by the SHA-256 of the generated C file, so a second tracker with
    the same problem (same horizon, rate, weights, drive) loads it without compiling again; it
    is checked before it is loaded and kept as :mod:`doorway.cache` keeps the planner's.
    """
    cc = compiler()  # the planner's: $CC, else gcc or cc; none with DOORWAY_COMPILE=0
    if cc is None:
        raise TrackerCompileError(
            "TrackerSettings.jit = True needs a C compiler (and DOORWAY_COMPILE not 0); set CC "
            "or jit = False"
        )
    with tempfile.TemporaryDirectory(prefix="doorway-build-") as tmp:
        gen = ca.CodeGenerator(f"{fn.name()}.c", {"with_header": False})
        gen.add(fn)
        source = Path(gen.generate(tmp + os.sep))
        digest = hashlib.sha256(source.read_bytes() + _CFLAGS.encode()).hexdigest()[:16]
        name = f"{fn.name()}_{digest}.so"
        lib = cache.lookup(name)
        if lib is None:
            cache.notice(f"compiling the tracker's {fn.name()} (once per machine, ~10 s) ...")
            built = Path(tmp, name)
            error = cache.compile_library(cc, (_CFLAGS, "-shared", "-fPIC"), source, built)
            if error:
                raise TrackerCompileError(
                    f"compiling {fn.name()} with {cc} failed ({error[:300]}); "
                    "set TrackerSettings.jit = False"
                )
            lib = cache.store(built, name)
    return ca.external(fn.name(), str(lib))


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class BaseTracker:
    """Nonlinear MPC tracking a plan's base path; build once, then call :meth:`step` per tick.

    A :class:`doorway.tracker.Tracker`.
    """

    name = "mpc"

    def __init__(self, plan: Plan, settings: TrackerSettings | None = None) -> None:
        self.settings = settings = settings or TrackerSettings()
        if plan.status != "solved":
            raise TrackerError(
                f"plan '{plan.scene}' has status {plan.status!r}; track only a solved plan"
            )
        if plan.drive not in BASE_INPUT_NAMES:
            raise TrackerError(f"plan drive {plan.drive!r} must be 'unicycle' or 'omni'")
        self.plan = plan
        self.drive = plan.drive
        self.nu = len(BASE_INPUT_NAMES[plan.drive])
        self.nx = NX_POSE + self.nu  # the pose and the previous input (for the rate penalty)
        self.H = settings.horizon
        self.dt = settings.dt
        self._step = base_step_function(plan.drive)
        self.np = NX_POSE + self.nu + (self.H + 1) * NX_POSE + self.H * self.nu
        self._lbu, self._ubu = self._input_box()
        self.failures = 0
        self._w: Array | None = None  # previous solution (layout of the backend)
        self._lam_g: Array | None = None
        self._u_last: Array | None = None  # last input returned
        self._u_seq: Array | None = None  # (H, nu) inputs of the last successful solve
        self._ticks_since = 0  # [-] ticks since that solve
        self._pred_heading = 0.0  # [rad] "rti": heading predicted for the next tick
        t0 = time.perf_counter()
        if settings.solver == "rti":
            self._build_rti()
        else:
            self._build_nlp()
        self.build_time_s = time.perf_counter() - t0

    @property
    def rate_hz(self) -> float:
        """[Hz] the re-solve rate, ``settings.rate_hz``."""
        return self.settings.rate_hz

    def set_plan(self, plan: Plan) -> None:
        """Follow ``plan`` from the next step on (a replan, on the same plan clock: the
        reference is sampled from it at every step; the warm start is kept, the new plan being
        the old one re-solved from the measured pose)."""
        self.plan = plan

    # ---- problem pieces ------------------------------------------------------------------------

    def _input_box(self) -> tuple[Array, Array]:
        s = self.settings
        if self.drive == "unicycle":
            hi = np.array([s.max_speed, s.max_turn_rate])
        else:
            hi = np.array([s.max_speed, s.max_speed, s.max_turn_rate])
        return -hi, hi

    def _weights(self) -> tuple[Array, Array]:
        """Per-input weights on the deviation from the reference and on the change per step."""
        s = self.settings
        if self.drive == "unicycle":
            return np.array([s.w_speed, s.w_turn]), np.array([s.w_speed_rate, s.w_turn_rate])
        return (
            np.array([s.w_speed, s.w_speed, s.w_turn]),
            np.array([s.w_speed_rate, s.w_speed_rate, s.w_turn_rate]),
        )

    def _unpack_p(self, p: ca.SX) -> tuple[ca.SX, ca.SX, list[ca.SX], list[ca.SX]]:
        """Parameter vector -> (pose0, u_prev, ref poses 0..H, ref inputs 0..H-1)."""
        nu, H = self.nu, self.H
        pose0 = p[0:NX_POSE]
        u_prev = p[NX_POSE : NX_POSE + nu]
        o = NX_POSE + nu
        refs = [p[o + NX_POSE * k : o + NX_POSE * (k + 1)] for k in range(H + 1)]
        o += NX_POSE * (H + 1)
        urefs = [p[o + nu * k : o + nu * (k + 1)] for k in range(H)]
        return pose0, u_prev, refs, urefs

    def _pose_residual(self, pose: ca.SX, ref: ca.SX, scale: float) -> ca.SX:
        """Weighted pose error; its squared norm is w_p |dp|^2 + w_h 2 (1 - cos dtheta)."""
        s = self.settings
        wp, wh = math.sqrt(s.w_position * scale), math.sqrt(s.w_heading * scale)
        return ca.vertcat(
            wp * (pose[0] - ref[0]),
            wp * (pose[1] - ref[1]),
            wh * (ca.cos(pose[2]) - ca.cos(ref[2])),
            wh * (ca.sin(pose[2]) - ca.sin(ref[2])),
        )

    def _input_residual(self, u: ca.SX, u_prev: ca.SX, uref: ca.SX) -> ca.SX:
        w_dev, w_rate = self._weights()
        return ca.vertcat(np.sqrt(w_dev) * (u - uref), np.sqrt(w_rate) * (u - u_prev))

    def _speed_constraint(self, u: ca.SX) -> ca.SX:
        """Omni only: vx^2 + vy^2 (<= max_speed^2)."""
        return u[0] ** 2 + u[1] ** 2

    def _function_options(self) -> dict[str, Any]:
        if not self.settings.jit:
            return {}
        return {"jit": True, "compiler": "shell", "jit_options": {"flags": [_CFLAGS]}}

    # ---- multiple shooting NLP (fatrop, ipopt, sqp) ----------------------------------------------

    def _build_nlp(self) -> None:
        s, nx, nu, H = self.settings, self.nx, self.nu, self.H
        p = ca.SX.sym("p", self.np)
        _, _, refs, urefs = self._unpack_p(p)
        w, g, lbg, ubg = [], [], [], []
        f = 0
        X = ca.SX.sym("X0", nx)
        w.append(X)
        for k in range(H):
            U = ca.SX.sym(f"U{k}", nu)
            w.append(U)
            pose, u_prev = X[:NX_POSE], X[NX_POSE:]
            if k > 0:
                f += ca.sumsqr(self._pose_residual(pose, refs[k], 1.0))
            f += ca.sumsqr(self._input_residual(U, u_prev, urefs[k]))
            X_next = ca.SX.sym(f"X{k + 1}", nx)
            w.append(X_next)
            g.append(X_next - ca.vertcat(self._step(pose, U, self.dt), U))
            lbg += [0.0] * nx
            ubg += [0.0] * nx
            if self.drive == "omni":
                g.append(self._speed_constraint(U))
                lbg.append(-ca.inf)
                ubg.append(s.max_speed**2)
            X = X_next
        f += ca.sumsqr(self._pose_residual(X[:NX_POSE], refs[H], s.w_terminal))
        self._nlp = {"x": ca.vertcat(*w), "p": p, "f": f, "g": ca.vertcat(*g)}
        self._lbg, self._ubg = np.array(lbg), np.array(ubg)
        self.nw = self._nlp["x"].numel()
        lbx = np.full(self.nw, -np.inf)
        ubx = np.full(self.nw, np.inf)
        for k in range(H):
            o = k * (nx + nu) + nx
            lbx[o : o + nu], ubx[o : o + nu] = self._lbu, self._ubu
        self._lbx, self._ubx = lbx, ubx
        self._solver = self._nlpsol(MU_INIT_WARM)
        self._solver_cold = self._nlpsol(MU_INIT_COLD)

    def _nlpsol(self, mu_init: float) -> ca.Function:
        s = self.settings
        common: dict[str, Any] = {"print_time": False, "expand": True, **self._function_options()}
        if s.solver == "ipopt":
            opts = {
                **common,
                "ipopt.print_level": 0,
                "ipopt.sb": "yes",
                "ipopt.max_iter": s.max_iterations,
                "ipopt.tol": 1e-6,
                "ipopt.warm_start_init_point": "yes",
                "ipopt.mu_init": mu_init,
            }
            return ca.nlpsol("base_tracker", "ipopt", self._nlp, opts)
        opts = {
            **common,
            "structure_detection": "auto",
            "equality": [bool(lo == hi) for lo, hi in zip(self._lbg, self._ubg, strict=True)],
            "debug": False,
            "fatrop.print_level": 0,
            "fatrop.max_iter": s.max_iterations,
            "fatrop.tolerance": 1e-6,
            "fatrop.tol_acceptable": 1e-4,
            "fatrop.acceptable_iter": 3,
            "fatrop.mu_init": mu_init,
        }
        return ca.nlpsol("base_tracker", "fatrop", self._nlp, opts)

    def nlp_functions(self) -> tuple[ca.Function, ca.Function]:
        """``(f(w, p), g(w, p))`` of the multiple-shooting NLP (for checks and tests)."""
        if self.settings.solver == "rti":
            r = self._rti_residual
            return (
                ca.Function("f", [self._rti_u, self._rti_p], [ca.sumsqr(r)]),
                ca.Function("g", [self._rti_u, self._rti_p], [self._rti_g]),
            )
        nlp = self._nlp
        return (
            ca.Function("f", [nlp["x"], nlp["p"]], [nlp["f"]]),
            ca.Function("g", [nlp["x"], nlp["p"]], [nlp["g"]]),
        )

    # ---- real-time iteration (single shooting, Gauss-Newton, qrqp) ------------------------

    def _build_rti(self) -> None:
        s, nu, H = self.settings, self.nu, self.H
        p = ca.SX.sym("p", self.np)
        pose0, u_prev0, refs, urefs = self._unpack_p(p)
        U = ca.SX.sym("U", nu * H)
        res, g = [], []
        pose, u_prev = pose0, u_prev0
        for k in range(H):
            u = U[nu * k : nu * (k + 1)]
            if k > 0:
                res.append(self._pose_residual(pose, refs[k], 1.0))
            res.append(self._input_residual(u, u_prev, urefs[k]))
            if self.drive == "omni":
                g.append(self._speed_constraint(u))
            pose, u_prev = self._step(pose, u, self.dt), u
        res.append(self._pose_residual(pose, refs[H], s.w_terminal))
        r = ca.vertcat(*res)
        gg = ca.vertcat(*g) if g else ca.SX(0, 1)
        J = ca.jacobian(r, U)
        lam = ca.SX.sym("lam", gg.numel())  # multipliers of the speed constraints (omni)
        # Gauss-Newton Hessian of the cost plus the (convex) curvature of the constraints, so
        # that iterating converges onto the speed circle instead of zig-zagging along it.
        Hgn = J.T @ J + ca.hessian(ca.dot(lam, gg), U)[0] if g else J.T @ J
        grad = J.T @ r
        Gj = ca.jacobian(gg, U)
        self._rti_u, self._rti_p, self._rti_residual, self._rti_g = U, p, r, gg
        qp_data = ca.Function(
            "rti_qp_data",
            [U, p, lam],
            [Hgn, grad, gg, Gj],
            ["U", "p", "lam"],
            ["H", "g", "c", "A"],
            {"cse": True},
        )
        self._rti_qp_data = compiled(qp_data) if s.jit else qp_data
        qp = {"h": Hgn.sparsity(), "a": Gj.sparsity()}
        qp_opts = {"print_iter": False, "print_header": False, "error_on_fail": False}
        self._qp = ca.conic("rti_qp", "qrqp", qp, qp_opts)
        self.nw = nu * H
        self._ubc = np.full(gg.numel(), s.max_speed**2)
        self._rti_lam = np.zeros(gg.numel())

    # ---- the tick --------------------------------------------------------------------------------

    def step(self, t: float, pose: Sequence[float] | Array) -> tuple[Array, TrackerInfo]:
        """Input for the measured ``pose`` (x [m], y [m], theta [rad]) at plan time ``t`` [s]."""
        t_step = time.perf_counter()
        x, y, th = (float(v) for v in pose)
        if not all(math.isfinite(v) for v in (x, y, th, float(t))):
            raise TrackerError(f"step(t={t!r}, pose={tuple(pose)!r}): values must be finite")
        times = t + self.dt * np.arange(self.H + 1)
        ref_pose, ref_u = reference(self.plan, times)
        th = self._unwrap_heading(th, ref_pose[0, 2])
        pose0 = np.array([x, y, th])
        u_prev = self._u_last if self._u_last is not None else ref_u[0]
        p = np.concatenate([pose0, u_prev, ref_pose.ravel(), ref_u[: self.H].ravel()])
        if self.settings.solver == "rti":
            u_seq, ok, status, iters, solve_time = self._solve_rti(p, ref_u)
        else:
            warm = self._w is not None
            u_seq, ok, status, iters, solve_time = self._solve_nlp(
                p, pose0, u_prev, ref_pose, ref_u
            )
            if not ok and warm:
                # a warm start can stall (seen with Fatrop on a degenerate tick: robot exactly
                # on a standing reference); retry once from the reference before falling back
                self._w = self._lam_g = None
                u_seq, ok, status, more, again = self._solve_nlp(p, pose0, u_prev, ref_pose, ref_u)
                iters, solve_time = iters + more, solve_time + again
        if ok:
            self._u_seq, self._ticks_since = u_seq, 0
            u = u_seq[0].copy()
        else:
            self.failures += 1
            self._ticks_since += 1
            u = self._fallback(ref_u)
            self._w = None  # the next tick starts again from the reference
            self._lam_g = None
        self._u_last = u
        err = math.hypot(x - ref_pose[0, 0], y - ref_pose[0, 1])
        info = TrackerInfo(
            solve_time_s=solve_time,
            step_time_s=time.perf_counter() - t_step,
            success=ok,
            status=status,
            iterations=iters,
            tracking_error_m=err,
            heading_error_rad=_wrap(th - ref_pose[0, 2]),
            failures=self.failures,
        )
        return u.copy(), info

    def _unwrap_heading(self, th: float, ref_heading: float) -> float:
        """Measured heading shifted by 2 pi k to lie nearest the predicted (or planned) one."""
        near = ref_heading
        if self._w is not None and self.settings.solver != "rti":
            near = float(self._w[self.nx + self.nu + 2])  # heading of X1 = now, predicted
        elif self._w is not None:
            near = self._pred_heading
        return th + 2.0 * math.pi * round((near - th) / (2.0 * math.pi))

    def _fallback(self, ref_u: Array) -> Array:
        """The last successful solution's input for now (shifted), else the feed-forward."""
        if self._u_seq is not None and self._ticks_since < self.H:
            u = self._u_seq[self._ticks_since].copy()
        else:
            u = ref_u[0].copy()
        u = np.clip(u, self._lbu, self._ubu)
        if self.drive == "omni":
            speed = math.hypot(u[0], u[1])
            if speed > self.settings.max_speed:
                u[:2] *= self.settings.max_speed / speed
        return u

    def _solve_nlp(
        self, p: Array, pose0: Array, u_prev: Array, ref_pose: Array, ref_u: Array
    ) -> tuple[Array, bool, str, int, float]:
        nx, nu, H = self.nx, self.nu, self.H
        x0 = np.concatenate([pose0, u_prev])
        warm = self._w is not None
        if not warm:
            w0 = np.empty(self.nw)
            blk = w0[: H * (nx + nu)].reshape(H, nx + nu)
            blk[:, :NX_POSE] = ref_pose[:H]
            blk[:, NX_POSE:nx] = np.vstack([u_prev, ref_u[: H - 1]])
            blk[:, nx:] = ref_u[:H]
            w0[H * (nx + nu) :] = np.concatenate([ref_pose[H], ref_u[H - 1]])
            lam0 = np.zeros(len(self._lbg))
        else:
            w0 = self._shift_ms(self._w)
            lam0 = self._shift_lam(self._lam_g)
        w0[:nx] = x0
        lbx, ubx = self._lbx.copy(), self._ubx.copy()
        lbx[:nx] = ubx[:nx] = x0
        max_iter = self.settings.max_iterations
        solver = self._solver if warm else self._solver_cold
        t0 = time.perf_counter()
        sol = solver(x0=w0, p=p, lbx=lbx, ubx=ubx, lbg=self._lbg, ubg=self._ubg, lam_g0=lam0)
        solve_time = time.perf_counter() - t0
        stats = solver.stats()
        w = np.asarray(sol["x"]).ravel()
        status = str(stats.get("return_status", "unknown"))
        iters = int(stats.get("iter_count", -1))
        ok = bool(stats.get("success", False))
        if self.settings.solver == "fatrop" and status == _FATROP_STOPPED and iters < max_iter:
            # Fatrop returns 1 both at max_iter and when it stops at an acceptable point
            # (tol_acceptable held for acceptable_iter iterations); the count tells them apart.
            ok, status = True, "StopAtAcceptablePoint"
        elif self.settings.solver == "fatrop":
            status = _FATROP_FLAGS.get(status, f"fatrop return flag {status}")
        g = np.asarray(sol["g"]).ravel()
        defect = float(np.max(np.maximum(self._lbg - g, g - self._ubg), initial=0.0))
        ok = ok and defect <= FEASIBILITY_TOL and bool(np.all(np.isfinite(w)))
        self._w = w
        self._lam_g = np.asarray(sol["lam_g"]).ravel()
        u_seq = w[: H * (nx + nu)].reshape(H, nx + nu)[:, nx:].copy()
        return u_seq, ok, status, iters, solve_time

    def _shift_ms(self, w: Array) -> Array:
        nx, nu, H = self.nx, self.nu, self.H
        out = w.copy()
        blk = out[: H * (nx + nu)].reshape(H, nx + nu)
        old = w[: H * (nx + nu)].reshape(H, nx + nu)
        blk[:-1] = old[1:]
        last_x = w[H * (nx + nu) :]
        blk[-1, :nx] = last_x
        blk[-1, nx:] = old[-1, nx:]
        u = old[-1, nx:]
        nxt = base_step(self.drive, last_x[:NX_POSE], u, self.dt)
        out[H * (nx + nu) :] = np.concatenate([nxt, u])
        return out

    def _shift_lam(self, lam: Array) -> Array:
        per = len(lam) // self.H
        out = lam.copy()
        out[:-per] = lam[per:]
        return out

    def _solve_rti(self, p: Array, ref_u: Array) -> tuple[Array, bool, str, int, float]:
        nu, H = self.nu, self.H
        if self._w is None:
            U = ref_u[:H].ravel().copy()
        else:
            U = np.concatenate([self._w[nu:], self._w[-nu:]])
        lbu = np.tile(self._lbu, H)
        ubu = np.tile(self._ubu, H)
        U = np.clip(U, lbu, ubu)
        lam = self._rti_lam if self._w is not None else np.zeros(len(self._ubc))
        ok, status, iters = True, "Solve_Succeeded", 0
        t0 = time.perf_counter()
        for _ in range(self.settings.rti_iterations):
            Hq, gq, c, A = self._rti_qp_data(U, p, lam)
            args: dict[str, Any] = {"h": Hq, "g": gq, "lbx": lbu - U, "ubx": ubu - U}
            if self.drive == "omni":
                args.update(a=A, lba=-np.inf, uba=self._ubc - np.asarray(c).ravel())
            sol = self._qp(**args)
            iters += 1
            qstats = self._qp.stats()
            if not qstats.get("success", False):
                ok, status = False, str(qstats.get("return_status", "qp failed"))
                break
            U = U + np.asarray(sol["x"]).ravel()
            lam = np.maximum(np.asarray(sol["lam_a"]).ravel(), 0.0)
        solve_time = time.perf_counter() - t0
        ok = ok and bool(np.all(np.isfinite(U)))
        self._w = U
        self._rti_lam = np.concatenate([lam[1:], lam[-1:]]) if len(lam) else lam
        self._pred_heading = float(p[2] + U[nu - 1] * self.dt)
        return U.reshape(H, nu).copy(), ok, status, iters, solve_time


@dataclass(frozen=True)
class ClosedLoopRun:
    """A tracker driving an ideal kinematic base (no slip, no delay) along its plan."""

    t: Array  # [s] (n,) simulation times, step 1/sim_rate_hz
    pose: Array  # [m, m, rad] (n, 3) simulated base pose at t
    error_m: Array  # [m] (n,) |position - plan position at t|
    inputs: Array  # (ticks, nu) inputs the tracker returned
    infos: tuple[TrackerInfo, ...]  # one per tracker tick

    @property
    def max_error_m(self) -> float:
        return float(self.error_m.max())

    @property
    def final_error_m(self) -> float:
        return float(self.error_m[-1])

    @property
    def solve_times_s(self) -> Array:
        return np.array([i.solve_time_s for i in self.infos])

    @property
    def failures(self) -> int:
        return sum(not i.success for i in self.infos)


def kinematic_closed_loop(
    tracker: BaseTracker,
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0),
    sim_rate_hz: float = 100.0,
    settle_s: float = 2.0,
) -> ClosedLoopRun:
    """Run ``tracker`` on an ideal base simulated with exact arcs (numpy, not the NMPC's model).

    The base starts at the plan's first pose plus ``offset`` (x [m], y [m], theta [rad]) and holds
    each input until the next tick; the run lasts the plan plus ``settle_s`` [s].
    """
    plan = tracker.plan
    ticks_every = sim_rate_hz / tracker.settings.rate_hz
    if abs(ticks_every - round(ticks_every)) > 1e-9 or round(ticks_every) < 1:
        raise TrackerError(
            f"sim_rate_hz = {sim_rate_hz!r} must be a whole multiple of "
            f"rate_hz = {tracker.settings.rate_hz!r}"
        )
    every = round(ticks_every)
    h = 1.0 / sim_rate_hz
    n = round((plan.duration + settle_s) * sim_rate_hz) + 1
    t = h * np.arange(n)
    pose = np.empty((n, NX_POSE))
    pose[0] = [plan.x[0] + offset[0], plan.y[0] + offset[1], plan.theta_base[0] + offset[2]]
    inputs, infos = [], []
    u = np.zeros(tracker.nu)
    for i in range(n - 1):
        if i % every == 0:
            u, info = tracker.step(float(t[i]), pose[i])
            inputs.append(u)
            infos.append(info)
        pose[i + 1] = base_step(tracker.drive, pose[i], u, h)
    ref, _ = reference(plan, t)
    error = np.hypot(pose[:, 0] - ref[:, 0], pose[:, 1] - ref[:, 1])
    return ClosedLoopRun(t, pose, error, np.array(inputs), tuple(infos))
