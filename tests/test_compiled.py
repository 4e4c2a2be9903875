"""The compiled, stage-mapped NLP (doorway.planning.codegen) against the flat SX problem."""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path, PurePosixPath

import casadi as ca
import numpy as np
import pytest

from doorway.planning import codegen, solvers
from doorway.planning.formulation import PAPER, ROBUST
from doorway.planning.guess import straight_line_guess, three_phase_guess
from doorway.planning.planner import plan, with_planner
from doorway.planning.transcription import build_nlp
from doorway.scene import load_scene

pytestmark = pytest.mark.skipif(codegen.compiler() is None, reason="no C compiler")

CASES = [
    ("push-left", ROBUST, {}),
    ("pull-right", ROBUST, {"objective": "time"}),  # free phase steps (tau states)
    ("push-left", PAPER, {}),  # penalty, fixed step, quadratic terminal
]


def _nlp(examples_dir, name, form, changes):
    scene = with_planner(load_scene(examples_dir / f"{name}.toml"), **changes)
    if form.guess == "straight":
        guess = straight_line_guess(scene, scene.goal.heading)
    else:
        guess = three_phase_guess(scene)
    return scene, build_nlp(scene, guess, form)


@pytest.mark.parametrize(("name", "form", "changes"), CASES)
@pytest.mark.parametrize("backend", ["ipopt", "fatrop"])
def test_mapped_derivatives_equal_the_flat_ones(examples_dir, name, form, changes, backend):
    _, nlp = _nlp(examples_dir, name, form, changes)
    tp = nlp.template
    fns = {f.name(): f for f in codegen.oracle_functions(tp, backend)}
    rng = np.random.default_rng(3)
    w = nlp.w0 + 0.05 * rng.standard_normal(nlp.w0.size)  # away from the guess's symmetries
    lam_g = rng.standard_normal(tp.g.numel())
    lam_f = 0.7
    lag = lam_f * tp.f + ca.dot(ca.DM(lam_g), tp.g)
    hess = ca.hessian(lag, tp.w)[0]
    outs = [tp.f, tp.g, ca.gradient(tp.f, tp.w), ca.jacobian(tp.g, tp.w), hess]
    ref = ca.Function("ref", [tp.w, tp.p], [*outs, ca.gradient(lag, tp.w)])(w, nlp.p)
    f, g, grad, jac, hess_ref, grad_lag_ref = (np.asarray(ca.DM(r).full()) for r in ref)
    np.testing.assert_allclose(fns["nlp_f"](w, nlp.p).full(), f, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(fns["nlp_g"](w, nlp.p).full(), g, rtol=1e-12, atol=1e-12)
    _, jac2 = fns["nlp_jac_g"](w, nlp.p)
    np.testing.assert_allclose(jac2.full(), jac, rtol=1e-12, atol=1e-12)
    grad2 = fns["nlp_grad_f"](w, nlp.p)
    grad2 = grad2[1] if backend == "ipopt" else grad2  # IPOPT's also returns f
    np.testing.assert_allclose(np.asarray(grad2.full()), grad, rtol=1e-12, atol=1e-12)
    out = fns["nlp_hess_l"](w, nlp.p, lam_f, lam_g)
    if backend == "ipopt":  # the upper triangle
        np.testing.assert_allclose(out.full(), np.triu(hess_ref), rtol=1e-10, atol=1e-10)
    else:
        grad_lag, hess2 = out
        np.testing.assert_allclose(hess2.full(), hess_ref, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(grad_lag.full(), grad_lag_ref, rtol=1e-10, atol=1e-10)
    _, _, grad_lag2, _ = fns["nlp_grad"](w, nlp.p, lam_f, lam_g)
    np.testing.assert_allclose(grad_lag2.full(), grad_lag_ref, rtol=1e-10, atol=1e-10)


def test_the_hessian_is_block_diagonal_by_stage(examples_dir):
    # what the stage mapping relies on: dynamics rows are linear in x_{k+1}, so no term of
    # the Lagrangian couples two stages
    _, nlp = _nlp(examples_dir, "pull-left", ROBUST, {})
    tp = nlp.template
    sp = ca.hessian(tp.f + ca.dot(ca.SX.sym("l", tp.g.numel()), tp.g), tp.w)[0].sparsity()
    rows, cols = (np.asarray(v) for v in sp.get_triplet())
    ns = tp.nx + tp.nu
    assert np.all(rows // ns == cols // ns)


@pytest.mark.parametrize("backend", ["ipopt", "fatrop"])
def test_compiled_and_virtual_machine_solves_agree(examples_dir, backend, monkeypatch):
    if backend not in solvers.BACKENDS:
        pytest.skip("casadi without Fatrop")
    _, nlp = _nlp(examples_dir, "pull-left", ROBUST, {})
    fast = solvers.solve_nlp(nlp, backend, 300, warm=True)
    assert codegen.compiled_problem(nlp.template, backend) is not None
    monkeypatch.setenv(codegen.COMPILE_ENV, "0")
    solvers.clear_cache()
    try:
        assert codegen.compiled_problem(nlp.template, backend) is None
        slow = solvers.solve_nlp(nlp, backend, 300, warm=True)
    finally:
        solvers.clear_cache()
    assert fast.found and slow.found
    assert fast.cost == pytest.approx(slow.cost, rel=1e-6)
    np.testing.assert_allclose(fast.w, slow.w, atol=1e-5)


def test_the_library_is_cached_on_disk(examples_dir, tmp_path, monkeypatch):
    _, nlp = _nlp(examples_dir, "push-left", ROBUST, {})
    monkeypatch.setenv(codegen.CACHE_ENV, str(tmp_path))
    codegen._BUILT.clear()
    try:
        first = codegen.compiled_problem(nlp.template, "ipopt")
        assert first is not None and first.startswith(str(tmp_path))
        stamp = os.stat(first).st_ino, Path(first).read_bytes()  # rebuilt: a new file
        codegen._BUILT.clear()

        def no_derivation(*args):
            raise AssertionError("a cached library must load without deriving the problem")

        monkeypatch.setattr(codegen, "oracle_functions", no_derivation)
        os.utime(first, (1000.0, 1000.0))
        assert codegen.compiled_problem(nlp.template, "ipopt") == first  # not rebuilt
        assert os.stat(first).st_mtime > 1000.0  # the load marked it as used (kept by pruning)
        with pytest.raises(AssertionError, match="cached library"):  # not on disk: derives
            codegen.compiled_problem(nlp.template, "fatrop")
        assert (os.stat(first).st_ino, Path(first).read_bytes()) == stamp
        assert not list(tmp_path.glob("*.part"))
    finally:
        codegen._BUILT.clear()


def test_the_library_name_follows_the_package_source(examples_dir, monkeypatch):
    # an edited or upgraded package must not load a library generated from other code
    _, nlp = _nlp(examples_dir, "push-left", ROBUST, {})
    cc = codegen.compiler()
    now = codegen.library_path(nlp.template, "ipopt", cc)
    assert codegen.library_path(nlp.template, "fatrop", cc) != now
    monkeypatch.setattr(codegen, "_package_source", lambda: b"other source")
    assert codegen.library_path(nlp.template, "ipopt", cc) != now


def test_the_library_name_follows_the_optimisation_flags(examples_dir, monkeypatch):
    # the suite compiles at -O0 (conftest): a user's -O1 library must never be taken for it
    _, nlp = _nlp(examples_dir, "push-left", ROBUST, {})
    cc = codegen.compiler()
    monkeypatch.delenv(codegen.OPTIMIZE_ENV, raising=False)
    assert codegen.compiler_flags() == ("-O1", "-shared", "-fPIC")
    default = codegen.library_path(nlp.template, "ipopt", cc)
    monkeypatch.setenv(codegen.OPTIMIZE_ENV, "-O0 -g0")
    assert codegen.compiler_flags() == ("-O0", "-g0", "-shared", "-fPIC")
    assert codegen.library_path(nlp.template, "ipopt", cc) != default


def test_the_cache_keeps_the_most_recently_used_libraries(examples_dir, tmp_path, monkeypatch):
    _, nlp = _nlp(examples_dir, "push-left", ROBUST, {})
    monkeypatch.setenv(codegen.CACHE_ENV, str(tmp_path))
    monkeypatch.setattr(codegen, "MAX_LIBRARIES", 3)
    codegen._BUILT.clear()
    old = []
    for i in range(4):  # libraries of earlier versions, the first the least recently used
        f = tmp_path / f"doorway_nlp_old{i}.so"
        f.write_bytes(b"")
        os.utime(f, (1000.0 + i, 1000.0 + i))
        old.append(f)
    try:
        path = codegen.compiled_problem(nlp.template, "ipopt")
        left = sorted(f.name for f in tmp_path.glob("*.so"))
        assert left == sorted([Path(path).name, old[2].name, old[3].name])
    finally:
        codegen._BUILT.clear()


def test_a_damaged_library_is_dropped_and_still_solves(examples_dir, tmp_path, monkeypatch):
    _, nlp = _nlp(examples_dir, "push-right", ROBUST, {})
    monkeypatch.setenv(codegen.CACHE_ENV, str(tmp_path))
    codegen._BUILT.clear()
    solvers.clear_cache()
    try:
        path = codegen.compiled_problem(nlp.template, "ipopt")
        assert path is not None
        open(path, "wb").close()  # truncated, as after a crash or a foreign machine's file
        with pytest.warns(RuntimeWarning, match="could not load the compiled NLP"):
            result = solvers.solve_nlp(nlp, "ipopt", 300, warm=True)
        assert result.found
        assert not list(tmp_path.glob("*.so"))  # removed, rebuilt by a later process
    finally:
        codegen._BUILT.clear()
        solvers.clear_cache()


def test_knots_only_first_attempt_falls_back_to_midpoint_clearance(examples_dir):
    # the first attempt keeps clearance at the knots only and relies on d_s between them; the
    # verifier checks the motion in between, and the cascade adds the midpoint rows when the
    # knots alone do not hold (here: 16 coarse steps, a 3 cm margin; the pull plans of before
    # 2026-12-16, which passed the free edge while opening, needed it at 30)
    scene = load_scene(examples_dir / "pull-left.toml")
    result = plan(scene)
    assert result.status == "solved"
    assert [a["midpoint_clearance"] for a in result.solver["attempts"]] == [False]
    coarse = replace(scene, robot=replace(scene.robot, safety_margin=0.03))
    result = plan(with_planner(coarse, steps=16))
    first, second = result.solver["attempts"]
    assert first["midpoint_clearance"] is False and not first["verified"]
    assert first["return_status"] in solvers.SUCCESS_STATUSES  # converged, rejected by verify
    assert second["midpoint_clearance"] is True and second["verified"]
    assert result.status == "solved"


def test_the_library_name_ignores_modules_outside_the_nlp():
    # editing the plot, verifier, simulator, initial guess or cascade must not recompile every
    # NLP; the files that decide the generated code (codegen's imports in the planning package,
    # the terms among them) are all hashed
    codegen._package_source.cache_clear()
    source = codegen._package_source()
    root = codegen.PACKAGE
    terms = {f"terms/{f.name}" for f in (root / "terms").glob("*.py")}
    core = {"transcription.py", "codegen.py", "problem.py", "model.py", "formulation.py"}
    assert core | terms <= set(codegen.PLANNING_SOURCES)
    assert not {"guess.py", "planner.py", "solvers.py"} & set(codegen.PLANNING_SOURCES)
    for name in ("guess.py", "planner.py", "solvers.py"):
        assert (root / name).read_bytes() not in source
    for name in codegen.PLANNING_SOURCES:
        assert (root / name).read_bytes() in source
    for name in ("plot.py", "verify.py", "simulation.py", "cli.py"):
        assert (root.parent / name).read_bytes() not in source
    # the planning package imports nothing else from doorway that could change the code
    import ast

    outside_ok = {
        "kinematics",  # unwrap_near: numbers, not code
        "geometry",  # the initial guess's distances: numbers, not code
        "cache",  # where libraries live, not what they hold
        "scene",  # records: their values are parameters
        "plan",  # control names, the plan record
        "verify",  # the planner verifies its plans; nothing of it enters the NLP
        "exceptions",
    }
    for name in codegen.PLANNING_SOURCES:
        package = ["doorway", "planning", *PurePosixPath(name).parent.parts]
        for node in ast.walk(ast.parse((root / name).read_text())):
            if not (isinstance(node, ast.ImportFrom) and node.level > 0):
                continue
            base = package[: len(package) - node.level + 1]
            if node.module:
                targets = [[*base, *node.module.split(".")]]
            else:  # from .. import cache
                targets = [[*base, alias.name] for alias in node.names]
            for target in targets:
                if target[:2] != ["doorway", "planning"]:
                    assert ".".join(target[1:]) in outside_ok, f"{name} imports {target}"
