"""NLP backends behind one call; each returns a :class:`SolverResult` record.

A backend turns a :class:`~doorway.planning.transcription.Template` into a CasADi ``nlpsol``
once and keeps it: scenes of the same structure only pass new parameters (the bounds are
constants of the structure). The problem is the compiled, stage-mapped library of
:mod:`doorway.planning.codegen` when a C compiler is available, CasADi's SX problem otherwise.
Backends register in :data:`BACKENDS` when CasADi has the plugin: ``ipopt`` (always, it ships
with the casadi wheel) and ``fatrop`` (the structure-exploiting interior-point solver, fed the
stage-wise layout of :mod:`doorway.planning.transcription`).
"""

from __future__ import annotations

import contextlib
import hashlib
import signal
import threading
import time
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from ..exceptions import DoorwayError
from .codegen import compiled_problem, forget
from .problem import Structure
from .transcription import NLP, Template

SUCCESS_STATUSES = frozenset(
    {"Solve_Succeeded", "Solved_To_Acceptable_Level", "SOLVER_RET_SUCCESS"}
)
FEASIBLE_TOL = 1e-6  # largest bound or constraint violation of an acceptable Fatrop stop


@dataclass
class SolverResult:
    """What a backend returns: the solution and how it was found."""

    found: bool  # the backend reports success
    w: np.ndarray  # solution vector (last iterate when not found)
    cost: float
    return_status: str
    iterations: int
    build_time_s: float  # [s] nlpsol construction paid by this call (0 when it was cached)
    solve_time_s: float  # [s] the call itself
    max_constraint_violation: float  # max over g of the bound violation
    worst_constraint: str  # name of the constraint group with that violation ("-" if none)
    name: str = "ipopt"
    extra: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "return_status": self.return_status,
            "iterations": self.iterations,
            "cost": self.cost,
            "build_time_s": self.build_time_s,
            "solve_time_s": self.solve_time_s,
            "max_constraint_violation": self.max_constraint_violation,
            "worst_constraint": self.worst_constraint,
        }


@dataclass(frozen=True)
class SolverOptions:
    """Backend settings that are baked into a built solver (part of its cache key)."""

    max_iterations: int = 3000
    verbose: bool = False
    tolerance: float = 1e-6  # IPOPT / Fatrop overall tolerance
    warm: bool = False  # trust the initial guess: small barrier parameter, little bound push


def _ipopt_options(o: SolverOptions) -> dict[str, Any]:
    opts: dict[str, Any] = {
        "ipopt.print_level": 5 if o.verbose else 0,
        "ipopt.sb": "yes",
        "print_time": False,
        "ipopt.max_iter": o.max_iterations,
        "ipopt.tol": o.tolerance,
        "ipopt.constr_viol_tol": 1e-6,
        "ipopt.acceptable_constr_viol_tol": 1e-5,
        "ipopt.mu_strategy": "adaptive",
    }
    if o.warm:
        # a collision-free guess near the optimum: start the barrier low and do not push the
        # guess away from its bounds (about half the iterations of the defaults on the examples)
        opts.update(
            {
                "ipopt.mu_strategy": "monotone",
                "ipopt.mu_init": 1e-3,
                "ipopt.bound_push": 1e-6,
                "ipopt.bound_frac": 1e-6,
            }
        )
    return opts


def _fatrop_options(tp: Template, o: SolverOptions) -> dict[str, Any]:
    opts: dict[str, Any] = {
        "structure_detection": "auto",
        "equality": [bool(e) for e in tp.equality],
        "print_time": False,
        "fatrop.print_level": 10 if o.verbose else 0,
        "fatrop.max_iter": o.max_iterations,
        "fatrop.tol": o.tolerance,
        "fatrop.mu_init": 1e-1,
    }
    if o.warm:  # as for IPOPT: small barrier, the guess kept where it is
        opts.update({"fatrop.mu_init": 1e-3, "fatrop.bound_push": 1e-6, "fatrop.bound_frac": 1e-6})
    return opts


_OPTIONS: dict[str, Callable[[Template, SolverOptions], dict[str, Any]]] = {
    "ipopt": lambda tp, o: _ipopt_options(o),
    "fatrop": _fatrop_options,
}
BACKENDS: tuple[str, ...] = tuple(name for name in _OPTIONS if ca.has_nlpsol(name))
_CACHE: dict[tuple[Structure, str, SolverOptions, bytes], ca.Function] = {}


def solver_for(
    tp: Template, backend: str, options: SolverOptions, bounds_key: bytes = b""
) -> tuple[ca.Function, float]:
    """The built solver of ``tp`` for ``backend`` and the build time it cost now [s].

    Fatrop's CasADi interface falls back to Fatrop's default options (iteration limit,
    tolerance, initial barrier) when it is called with bounds (``lbx``/``ubx`` or ``lbg``/``ubg``)
    other than those of its previous call, so a Fatrop solver is reused only for identical
    bounds (``bounds_key``). The template's bounds are constants of its structure, so that is
    one solver per structure unless a caller edits an NLP's bounds; IPOPT solvers are reused for
    every scene of the structure.
    """
    key = (tp.structure, backend, options, bounds_key if backend == "fatrop" else b"")
    if key in _CACHE:
        return _CACHE[key], 0.0
    t0 = time.perf_counter()
    opts = _OPTIONS[backend](tp, options)
    library = compiled_problem(tp, backend)
    solver = None
    if library is not None:  # the stage-mapped, compiled problem (see doorway.planning.codegen)
        try:
            solver = ca.nlpsol(f"doorway_{backend}", backend, library, opts)
        except RuntimeError as exc:  # a damaged or foreign cache file: drop it, use SX
            warnings.warn(
                f"could not load the compiled NLP {library} ({exc}); removed it, using "
                "CasADi's virtual machine for this structure",
                RuntimeWarning,
                stacklevel=2,
            )
            forget(tp, backend)
    if solver is None:  # CasADi's SX virtual machine on the flat problem
        problem = {"x": tp.w, "p": tp.p, "f": tp.f, "g": tp.g}
        solver = ca.nlpsol(f"doorway_{backend}", backend, problem, {**opts, "expand": True})
    _CACHE[key] = solver
    return solver, time.perf_counter() - t0


_BOUNDS_DM: dict[bytes, tuple[ca.DM, ...]] = {}


def _bounds_dm(key: bytes, bounds: tuple[np.ndarray, ...]) -> tuple[ca.DM, ...]:
    """The bounds as CasADi matrices, converted once per distinct bounds (``key`` hashes them):
    they are constants of a structure, and converting ~2000 numbers costs ~0.2 ms a call."""
    dm = _BOUNDS_DM.get(key)
    if dm is None:
        if len(_BOUNDS_DM) >= 64:
            _BOUNDS_DM.clear()
        dm = _BOUNDS_DM[key] = tuple(ca.DM(b) for b in bounds)
    return dm


@contextlib.contextmanager
def _signals_kept() -> Iterator[None]:
    """Re-raise a Ctrl-C (or the CLI's SIGTERM) that arrived during a solve.

    CasADi turns the exception a signal handler raises inside a solve into a failed solve
    (IPOPT: ``NonIpopt_Exception_Thrown``), and the planner's cascade would carry on with the
    next attempt as if nothing had happened. The handlers are wrapped to remember it.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[BaseException] = []
    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}

    def wrap(handler: Callable) -> Callable:
        def remembered(signum: int, frame: Any) -> None:
            try:
                handler(signum, frame)
            except BaseException as exc:
                caught.append(exc)
                raise

        return remembered

    for sig, handler in previous.items():
        if callable(handler):
            signal.signal(sig, wrap(handler))
    try:
        yield
    finally:
        for sig, handler in previous.items():
            if callable(handler):
                signal.signal(sig, handler)
    if caught:
        raise caught[0]


def clear_cache() -> None:
    """Forget every built solver (the next scene of each structure builds again)."""
    _CACHE.clear()


def solve_nlp(
    nlp: NLP,
    backend: str = "ipopt",
    max_iterations: int = 3000,
    verbose: bool = False,
    *,
    warm: bool = False,
    tolerance: float = 1e-6,
) -> SolverResult:
    if backend not in BACKENDS:
        raise DoorwayError(
            f"solver {backend!r} is not available here; choose one of {', '.join(BACKENDS)}"
        )
    options = SolverOptions(max_iterations, verbose, tolerance, warm)
    bounds = (nlp.lbw, nlp.ubw, nlp.lbg, nlp.ubg)
    sizes = np.array([b.size for b in bounds], dtype=np.int64).tobytes()
    bounds_key = hashlib.sha1(sizes + b"".join(b.tobytes() for b in bounds)).digest()
    solver, build = solver_for(nlp.template, backend, options, bounds_key)
    t1 = time.perf_counter()
    lbx, ubx, lbg, ubg = _bounds_dm(bounds_key, bounds)
    with _signals_kept():
        sol = solver(x0=nlp.w0, p=nlp.p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    t2 = time.perf_counter()
    stats = solver.stats()
    g = np.asarray(sol["g"]).ravel()
    w = np.asarray(sol["x"]).ravel()
    per_row = np.maximum(nlp.lbg - g, g - nlp.ubg)
    per_row = np.where(np.isnan(per_row), np.inf, per_row)
    worst = int(np.argmax(per_row)) if per_row.size else 0
    viol = max(float(per_row[worst]) if per_row.size else 0.0, 0.0)
    bound_viol = float(np.max(np.maximum(nlp.lbw - w, w - nlp.ubw), initial=0.0))
    worst_name = nlp.g_names[worst] if viol > 0.0 else "-"
    if bound_viol > viol:
        viol, worst_name = bound_viol, "variable bounds"
    status = stats.get("return_status", "unknown")
    iterations = int(stats.get("iter_count", -1))
    acceptable = False
    if not isinstance(status, str):  # Fatrop reports a number: 0 converged, 1 stopped early
        if status == 0:
            status = "SOLVER_RET_SUCCESS"
        elif status == 1 and 0 <= iterations < max_iterations and viol <= FEASIBLE_TOL:
            # flag 1 below the iteration limit (in force: see solver_for) at a feasible point
            status, acceptable = "Solved_To_Acceptable_Level", True
        elif status == 1 and iterations >= max_iterations:
            status = "Maximum_Iterations_Exceeded"
        else:
            status = str(stats.get("unified_return_status", status))
    found = bool(stats.get("success", False)) or acceptable
    if backend == "ipopt":
        found = found or status in SUCCESS_STATUSES
    return SolverResult(
        found=bool(found and np.all(np.isfinite(w))),
        w=w,
        cost=float(sol["f"]),
        return_status=status,
        iterations=iterations,
        build_time_s=build,
        solve_time_s=t2 - t1,
        max_constraint_violation=viol,
        worst_constraint=worst_name,
        name=backend,
    )
