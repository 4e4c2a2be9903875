"""The NLP of a template as compiled C: stage derivatives mapped over the horizon.

CasADi's default path evaluates the NLP's functions (cost, constraints, their Jacobian and the
Hessian of the Lagrangian) in its SX virtual machine, as one flat expression graph over all N
stages. That graph is too large to compile (about 18 MB of C for the Hessian alone), but every
stage of a :class:`~doorway.planning.transcription.Template` is the same function of its own
``(x_k, u_k, x_{k+1})`` and parameters. So here each stage's derivatives are derived
symbolically once (small SX functions), *mapped* over the stages and scattered into the global
sparse Jacobian and Hessian by constant index lists, and the whole set of functions a solver asks
for (``nlp_f``, ``nlp_g``, ``nlp_grad_f``, ``nlp_jac_g``, ``nlp_hess_l``, ...) is generated as C,
compiled with the system's C compiler and loaded as the solver's problem. The generated code is
small (one body per stage kind plus loops) and compiles in seconds; the shared library is kept in
a cache directory keyed by a hash of what decides it (the source of the modules the code follows
from, the structure, the backend, the toolchain), so each structure compiles once per machine and
a cached library is loaded without deriving anything.

The Hessian of the Lagrangian is block diagonal in ``(x_k, u_k)`` because the dynamics rows are
``x_{k+1} - F(x_k, u_k)``, linear in ``x_{k+1}``; the stage functions rely on that.

Without a C compiler (or with ``DOORWAY_COMPILE=0``) :func:`compiled_problem` returns ``None`` and
the solvers use CasADi's SX problem as before.
"""

from __future__ import annotations

import ast
import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
import warnings
from functools import lru_cache
from pathlib import Path, PurePosixPath

import casadi as ca
import numpy as np

from .. import cache
from ..cache import cache_dir
from .problem import Structure
from .transcription import Template

CACHE_ENV = cache.CACHE_ENV  # the cache directory (default ~/.cache/doorway), see doorway.cache
COMPILE_ENV = cache.COMPILE_ENV  # "0" disables compilation

OPTIMIZE_ENV = cache.OPTIMIZE_ENV  # e.g. "-O0": compiles in 3 s instead of 8, solves ~1.3x slower
OPTIMIZE_FLAGS = "-O1"  # the default: the planning benchmark's times are for these
LIBRARY_FLAGS = ("-shared", "-fPIC")
MAX_LIBRARIES = 256  # the cache keeps this many libraries (~0.5 MB each), the least used go
COMPILE_SECONDS = 8  # [s] about what one structure's derivation and compile takes (2 cores, -O1)


def compiler_flags() -> tuple[str, ...]:
    """The compiler's flags: ``$DOORWAY_CFLAGS`` (default ``-O1``) and those of a library.

    The test suite sets ``-O0``: on 2 cores gcc takes ~3 s for a structure instead of ~8 s and
    the solves are ~1.3x slower (husky-pull 175 ms instead of 120 ms), a fair trade where each
    structure is solved a few times. The flags are part of a library's key, so libraries built
    with other flags are never mixed up.
    """
    return (*os.environ.get(OPTIMIZE_ENV, OPTIMIZE_FLAGS).split(), *LIBRARY_FLAGS)


def compiler() -> str | None:
    """The C compiler used, or None when compilation is off or none is installed."""
    if os.environ.get(COMPILE_ENV, "1") == "0":
        return None
    return shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")


def _nonzeros(expr: ca.SX) -> tuple[ca.SX, ca.Sparsity]:
    return ca.vertcat(*expr.nonzeros()), expr.sparsity()


class _StageDerivatives:
    """Symbolic derivatives of one stage kind, as functions of the stage's arguments."""

    def __init__(self, tp: Template, kind: str, triangular: bool) -> None:
        F = tp.stages[kind]
        last = kind == "last"
        self.args = [ca.SX.sym(F.name_in(i), F.sparsity_in(i)) for i in range(F.n_in())]
        g, cost = F(*self.args)
        z = self.args[0] if last else ca.vertcat(*self.args[:3])  # (x, [u, x_next])
        zh = self.args[0] if last else ca.vertcat(*self.args[:2])  # the Hessian's block
        lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", g.numel())
        jac_nz, self.jac_sp = _nonzeros(ca.jacobian(g, z))
        grad = ca.gradient(cost, zh)
        lag = lam_f * cost + ca.dot(lam_g, g)
        hess = ca.hessian(lag, zh)[0]
        if triangular:  # IPOPT takes the upper triangle, Fatrop the whole matrix
            hess = ca.triu(hess)
        hess_nz, self.hess_sp = _nonzeros(hess)
        self.ng = g.numel()
        self.jac = ca.Function(f"{F.name()}_jac", self.args, [jac_nz])
        self.grad = ca.Function(f"{F.name()}_grad", self.args, [grad])
        self.hess = ca.Function(f"{F.name()}_hess", [*self.args, lam_f, lam_g], [hess_nz])


def _scatter(
    n_rows: int, n_cols: int, blocks: list[tuple[ca.Sparsity, int, list[int]]]
) -> tuple[ca.Sparsity, np.ndarray]:
    """Global sparsity of stacked local blocks and, per global nonzero, its stacked index.

    ``blocks`` lists (local sparsity, row offset, global column of each local column).
    """
    rows, cols = [], []
    for sp, r0, colmap in blocks:
        r, c = sp.get_triplet()
        rows.extend(np.asarray(r, dtype=int) + r0)
        cols.extend(np.asarray(colmap, dtype=int)[np.asarray(c, dtype=int)])
    rows, cols = [int(r) for r in rows], [int(c) for c in cols]
    sp = ca.Sparsity.triplet(n_rows, n_cols, rows, cols)
    idx = np.asarray(sp.get_nz([r + c * n_rows for r, c in zip(rows, cols, strict=True)]))
    if len(np.unique(idx)) != len(idx) or len(idx) != sp.nnz() or idx.min() < 0:
        raise AssertionError("stage blocks overlap; the stage layout is broken")
    order = np.empty(len(idx), dtype=int)
    order[idx] = np.arange(len(idx))
    return sp, order


def oracle_functions(tp: Template, backend: str) -> list[ca.Function]:
    """The functions CasADi's ``backend`` evaluates, built from mapped stage derivatives.

    Names and signatures are those of ``nlpsol(...).generate_dependencies()``, which differ
    between backends (IPOPT: ``nlp_grad_f`` also returns f, ``nlp_hess_l`` only the upper
    triangle; Fatrop: the gradient alone, the full Hessian with the Lagrangian's gradient).
    """
    m = _MappedStages(tp, triangular=backend == "ipopt")
    w, p, lam_f, lam_g = m.w, m.p, m.lam_f, m.lam_g
    g0, c0 = m.call("first", tp.stages["first"])
    gm, cm = m.call("middle", tp.stages["middle"])
    gN, cN = m.call("last", tp.stages["last"])
    g = ca.vertcat(g0, ca.vec(gm), gN)
    f = c0 + ca.sum2(cm) + cN
    jac = m.jacobian()
    grad = m.stacked("grad")  # gradient of f (stage blocks do not overlap in (x_k, u_k))
    hess = m.hessian()
    grad_lag = lam_f * grad + ca.mtimes(jac.T, lam_g)  # gradient of lam_f f + lam_g' g
    lag = lam_f * f + ca.dot(lam_g, g)

    xp, lfg = ["x", "p"], ["x", "p", "lam_f", "lam_g"]
    if backend == "ipopt":
        grad_f = ca.Function("nlp_grad_f", [w, p], [f, grad], xp, ["f", "grad_f_x"])
        hess_l = ca.Function(
            "nlp_hess_l", [w, p, lam_f, lam_g], [hess], lfg, ["triu_hess_gamma_x_x"]
        )
    else:
        grad_f = ca.Function("nlp_grad_f", [w, p], [grad], xp, ["grad_f_x"])
        hess_l = ca.Function(
            "nlp_hess_l",
            [w, p, lam_f, lam_g],
            [grad_lag, hess],
            lfg,
            ["grad_gamma_x", "hess_gamma_x_x"],
        )
    return [
        ca.Function("nlp", [w, p], [f, g], xp, ["f", "g"]),
        ca.Function("nlp_f", [w, p], [f], xp, ["f"]),
        ca.Function("nlp_g", [w, p], [g], xp, ["g"]),
        grad_f,
        ca.Function("nlp_jac_g", [w, p], [g, jac], xp, ["g", "jac_g_x"]),
        hess_l,
        ca.Function(
            "nlp_grad",
            [w, p, lam_f, lam_g],
            [f, g, grad_lag, ca.gradient(lag, p)],
            lfg,
            ["f", "g", "grad_gamma_x", "grad_gamma_p"],
        ),
    ]


class _MappedStages:
    """The NLP's symbols split into stages, and each stage kind's functions called on them."""

    def __init__(self, tp: Template, triangular: bool) -> None:
        N, nx, nu = tp.n_steps, tp.nx, tp.nu
        self.N, self.nx, self.ns = N, nx, nx + nu
        self.n_w, self.n_g = tp.n_w, tp.n_g
        self.w, self.p = ca.MX.sym("x", tp.n_w), ca.MX.sym("p", tp.p.numel())
        self.lam_f, self.lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", tp.n_g)
        W = ca.reshape(self.w[: N * self.ns], self.ns, N)
        self.X = ca.horzcat(W[:nx, :], self.w[N * self.ns :])  # (nx, N + 1)
        self.U = W[nx:, :]
        self.pg = self.p[: tp.n_global_params]
        self.PS = ca.reshape(self.p[tp.n_global_params :], tp.n_stage_params, N + 1)
        self.der = {k: _StageDerivatives(tp, k, triangular) for k in ("first", "middle", "last")}
        ng0, ngm = self.der["first"].ng, self.der["middle"].ng
        self.g_off = [0] + [ng0 + ngm * (k - 1) for k in range(1, N + 1)]  # first row of stage k
        lam_g, g_off = self.lam_g, self.g_off
        self.lam = {  # each stage kind's share of lam_g, in the layout of its calls below
            "first": lam_g[g_off[0] : g_off[1]],
            "middle": ca.reshape(lam_g[g_off[1] : g_off[N]], ngm, N - 1),
            "last": lam_g[g_off[N] :],
        }

    def stage_cols(self, k: int, last: bool, with_next: bool) -> list[int]:
        ns = self.ns
        cols = list(range(k * ns, k * ns + (self.nx if last else ns)))
        if with_next:
            cols += list(range((k + 1) * ns, (k + 1) * ns + self.nx))
        return cols

    def call(self, kind: str, f: ca.Function, *extra: ca.MX) -> ca.MX:
        """f on every stage of ``kind`` (the middle stages through a serial map)."""
        X, U, pg, PS, N = self.X, self.U, self.pg, self.PS, self.N
        if kind == "first":
            return f(X[:, 0], U[:, 0], X[:, 1], pg, PS[:, 0], *extra)
        if kind == "last":
            return f(X[:, N], pg, PS[:, N], *extra)
        return f.map(N - 1, "serial")(X[:, 1:N], U[:, 1:N], X[:, 2 : N + 1], pg, PS[:, 1:N], *extra)

    def stacked(self, fn: str, with_lam: bool = False) -> ca.MX:
        """The stage derivative ``fn`` of every stage, stage after stage, in one column."""
        first, middle, last = (
            self.call(k, getattr(self.der[k], fn), *((self.lam_f, self.lam[k]) if with_lam else ()))
            for k in ("first", "middle", "last")
        )
        return ca.vertcat(first, ca.vec(middle), last)

    def jacobian(self) -> ca.MX:
        """Jacobian of g: each stage's rows against its (x_k, u_k, x_{k+1})."""
        der, N, g_off = self.der, self.N, self.g_off
        blocks = [(der["first"].jac_sp, 0, self.stage_cols(0, False, True))]
        blocks += [
            (der["middle"].jac_sp, g_off[k], self.stage_cols(k, False, True)) for k in range(1, N)
        ]
        blocks += [(der["last"].jac_sp, g_off[N], self.stage_cols(N, True, False))]
        jac_sp, jac_order = _scatter(self.n_g, self.n_w, blocks)
        return ca.MX(jac_sp, self.stacked("jac")[jac_order.tolist()])

    def hessian(self) -> ca.MX:
        """Hessian of the Lagrangian: block diagonal in (x_k, u_k)."""
        der, N, ns = self.der, self.N, self.ns
        hblocks = [(der["first"].hess_sp, 0, self.stage_cols(0, False, False))]
        hblocks += [
            (der["middle"].hess_sp, k * ns, self.stage_cols(k, False, False)) for k in range(1, N)
        ]
        hblocks += [(der["last"].hess_sp, N * ns, self.stage_cols(N, True, False))]
        hess_sp, hess_order = _scatter(self.n_w, self.n_w, hblocks)
        return ca.MX(hess_sp, self.stacked("hess", with_lam=True)[hess_order.tolist()])


_BUILT: dict[tuple[Structure, str], str | None] = {}


def _toolchain(cc: str) -> str:
    """What, besides the source, decides the library: machine, compiler and its version, flags."""
    return "|".join([_compiler_version(cc), *compiler_flags(), ca.__version__])


@lru_cache(maxsize=8)
def _compiler_version(cc: str) -> str:
    try:
        version = subprocess.run([cc, "--version"], capture_output=True, text=True).stdout
    except OSError:
        version = ""
    first = version.splitlines()[0] if version else cc
    return "|".join([platform.machine(), platform.system(), first])


def forget(tp: Template, backend: str) -> None:
    """Drop ``tp``'s library for ``backend`` (unloadable, e.g. a damaged cache file)."""
    path = _BUILT.pop((tp.structure, backend), None)
    if path:
        cache.forget(Path(path))
    _BUILT[(tp.structure, backend)] = None  # this process uses CasADi's SX problem from now on


def compiled_problem(tp: Template, backend: str) -> str | None:
    """Path of the compiled shared library of ``tp``'s NLP for ``backend``, or None.

    Built once per machine (cached on disk, see :func:`library_path`) and looked up once per
    process; None when no C compiler is available or compilation is switched off.
    """
    cc = compiler()
    if cc is None:
        return None
    key = (tp.structure, backend)
    if key not in _BUILT:
        _BUILT[key] = _build(tp, backend, cc)
    return _BUILT[key]


PACKAGE = Path(__file__).parent  # doorway/planning


def _planning_sources() -> tuple[str, ...]:
    """This module and the planning modules it imports, directly or not (imports under
    ``TYPE_CHECKING`` are types, not code): the template, its terms and the model."""
    seen: set[str] = set()
    todo = ["codegen.py"]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        todo.extend(_planning_imports(name))
    return tuple(sorted(seen))


def _planning_imports(name: str) -> list[str]:
    """Files of the planning package that module ``name`` imports at run time."""
    tree = ast.parse((PACKAGE / name).read_text(encoding="utf-8"))
    typing_only = {
        id(n)
        for node in ast.walk(tree)
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)
        for n in ast.walk(node)
    }
    here = PurePosixPath(name).parent
    out = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.ImportFrom) or node.level == 0 or id(node) in typing_only:
            continue
        if node.level - 1 > len(here.parts):
            continue  # outside the planning package
        base = PurePosixPath(*here.parts[: len(here.parts) - (node.level - 1)])
        prefix = node.module.split(".") if node.module else []
        # "from .terms import clearance": the package and, where they are modules, the names
        for module in [prefix] * bool(prefix) + [[*prefix, a.name] for a in node.names]:
            path = base.joinpath(*module)
            for candidate in (path.with_suffix(".py"), path / "__init__.py"):
                if (PACKAGE / candidate).is_file():
                    out.append(candidate.as_posix())
            init = path.parent / "__init__.py"  # a subpackage's module runs its __init__ first
            if path.parent.parts and (PACKAGE / init).is_file():
                out.append(init.as_posix())
    return out


# The files the generated NLP code follows from (with the structure): codegen's import closure
# in the planning package (the terms, the template, the model). Editing any other module (the
# guess, the cascade, the plot, the verifier, the simulator) must not recompile every NLP.
PLANNING_SOURCES = _planning_sources()


@lru_cache(maxsize=1)
def _package_source() -> bytes:
    """The source of the modules that decide the template and its derivatives (with the
    structure): :data:`PLANNING_SOURCES`."""
    return b"".join(name.encode() + (PACKAGE / name).read_bytes() for name in PLANNING_SOURCES)


def library_path(tp: Template, backend: str, cc: str) -> Path:
    """Where the library of ``tp`` for ``backend`` is cached.

    The name hashes what decides the generated code and its machine code: the package's source,
    the structure, the backend and the toolchain (machine, compiler, flags, CasADi version). So
    a library already on disk is loaded without deriving or generating anything.
    """
    recipe = b"|".join(
        [_package_source(), repr(tp.structure).encode(), backend.encode(), _toolchain(cc).encode()]
    )
    return cache_dir() / f"doorway_nlp_{hashlib.sha1(recipe).hexdigest()[:20]}.so"


def _build(tp: Template, backend: str, cc: str) -> str | None:
    out = library_path(tp, backend, cc)
    found = cache.lookup(out.name)  # checked against its size and checksum before any load
    if found is not None:
        return str(found)
    cache.notice(
        f"compiling the NLP for a new structure ({tp.n_steps} steps, {backend}; once per "
        f"machine, ~{COMPILE_SECONDS} s) into {out.parent} ..."
    )
    name = "doorway_nlp"
    gen = ca.CodeGenerator(f"{name}.c", {"with_header": False})
    for fn in oracle_functions(tp, backend):
        gen.add(fn)
    try:
        with tempfile.TemporaryDirectory(prefix="doorway-build-") as tmp:  # removed on Ctrl-C too
            gen.generate(tmp + os.sep)
            built = Path(tmp, out.name)
            error = cache.compile_library(cc, compiler_flags(), Path(tmp, f"{name}.c"), built)
            if error:
                raise OSError(error[:300])
            stored = cache.store(built, out.name)
    except (OSError, RuntimeError) as exc:  # no room even in the temporary directory, ...
        warnings.warn(
            f"could not compile the NLP ({exc}); using CasADi's virtual machine (slower)",
            RuntimeWarning,
            stacklevel=3,
        )
        return None
    if stored.parent == out.parent:
        _prune(out.parent, keep=stored)
    return str(stored)


def _prune(directory: Path, keep: Path) -> None:
    """Remove the least recently used libraries beyond :data:`MAX_LIBRARIES` (every upgrade or
    edit of the package compiles new ones; the old ones would pile up)."""
    stamped = []
    for f in directory.glob("doorway_nlp_*.so"):
        try:
            stamped.append((f.stat().st_mtime, f))
        except OSError:  # removed by another process meanwhile
            continue
    stamped.sort()
    for _, old in stamped[: max(0, len(stamped) - MAX_LIBRARIES)]:
        if old != keep:
            cache.forget(old)  # best effort: one we cannot remove stays
    cache.remove_debris(directory)  # .part files of killed processes, orphaned checksums
