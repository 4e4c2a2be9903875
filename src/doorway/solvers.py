"""NLP backends behind one call; each returns a :class:`SolverResult` record.

Backends register themselves in :data:`BACKENDS` if CasADi has the plugin. IPOPT is always there
(it ships with the casadi wheel).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from .exceptions import DoorwayError
from .transcription import NLP

SUCCESS_STATUSES = frozenset({"Solve_Succeeded", "Solved_To_Acceptable_Level"})


@dataclass
class SolverResult:
    """What a backend returns: the solution and how it was found."""

    found: bool  # the backend reports success
    w: np.ndarray  # solution vector (last iterate when not found)
    cost: float
    return_status: str
    iterations: int
    build_time_s: float  # [s] nlpsol construction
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


def _ipopt(nlp: NLP, max_iterations: int, verbose: bool) -> SolverResult:
    opts = {
        "ipopt.print_level": 5 if verbose else 0,
        "ipopt.sb": "yes",
        "print_time": False,
        "ipopt.max_iter": max_iterations,
        "ipopt.tol": 1e-6,
        "ipopt.constr_viol_tol": 1e-6,
        "ipopt.acceptable_constr_viol_tol": 1e-5,
        "ipopt.mu_strategy": "adaptive",
    }
    return _solve_with("ipopt", nlp, opts)


def _solve_with(plugin: str, nlp: NLP, opts: dict[str, Any]) -> SolverResult:
    t0 = time.perf_counter()
    solver = ca.nlpsol("doorway", plugin, {"x": nlp.w, "f": nlp.f, "g": nlp.g}, opts)
    t1 = time.perf_counter()
    sol = solver(x0=nlp.w0, lbx=nlp.lbw, ubx=nlp.ubw, lbg=nlp.lbg, ubg=nlp.ubg)
    t2 = time.perf_counter()
    stats = solver.stats()
    g = np.asarray(sol["g"]).ravel()
    per_row = np.maximum(nlp.lbg - g, g - nlp.ubg)
    worst = int(np.argmax(per_row)) if per_row.size else 0
    viol = max(float(per_row[worst]) if per_row.size else 0.0, 0.0)
    worst_name = nlp.g_names[worst] if viol > 0.0 else "-"
    status = str(stats.get("return_status", "unknown"))
    return SolverResult(
        found=bool(stats.get("success", False)) or status in SUCCESS_STATUSES,
        w=np.asarray(sol["x"]).ravel(),
        cost=float(sol["f"]),
        return_status=status,
        iterations=int(stats.get("iter_count", -1)),
        build_time_s=t1 - t0,
        solve_time_s=t2 - t1,
        max_constraint_violation=viol,
        worst_constraint=worst_name,
        name=plugin,
    )


BACKENDS: dict[str, Callable[[NLP, int, bool], SolverResult]] = {"ipopt": _ipopt}


def solve_nlp(
    nlp: NLP, backend: str = "ipopt", max_iterations: int = 3000, verbose: bool = False
) -> SolverResult:
    if backend not in BACKENDS:
        raise DoorwayError(
            f"solver {backend!r} is not available here; choose one of {', '.join(sorted(BACKENDS))}"
        )
    return BACKENDS[backend](nlp, max_iterations, verbose)
