"""A seeded mutator of scene and plan files, and the CLI contract every mutant must keep.

The contract (README, "Exit codes"): ``doorway plan`` / ``doorway verify`` on any file ends with
exit 0 and a verified plan, or exit 1 or 2 with one line of message on stderr; never a
traceback, never longer than :data:`CASE_BOUND_S`. Used by ``tests/test_fuzz.py`` (a few hundred
cases in ``make test``) and ``benchmarks/fuzz.py`` (thousands).
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from doorway import cli
from doorway.scene import dumps_toml

CASE_BOUND_S = 120.0  # [s] the longest a single command may take on any mutant
# keys whose valid values change the NLP's structure (a compile per new value): in the quick
# mode they only receive invalid values, so a few hundred cases run in a minute
STRUCTURAL = {"steps", "drive", "formulation", "objective", "solver"}

HUGE_INT = 10**400  # beyond a float: OverflowError in naive code
PATHOLOGICAL: tuple[Any, ...] = (
    0,
    -1,
    1,
    0.5,
    -0.0,
    1e-300,
    1e300,
    -1e300,
    1e160,
    1e9,
    3600.5,
    HUGE_INT,
    -HUGE_INT,
    "",
    "x",
    "1.0",
    True,
    [],
    [1.0],
    [1.0, 2.0, 3.0, 4.0],
    [[1.0, 2.0]],
    {},
    {"a": 1},
)


@dataclass
class Case:
    """One mutant: the file's text (or bytes) and what was done to it."""

    kind: str  # "scene" or "plan"
    data: bytes
    what: str


def _leaves(obj: Any, path: tuple = ()) -> list[tuple]:
    """Paths (tuples of keys and indices) of every value in a nested dict/list, inner ones too."""
    out = [path] if path else []
    if isinstance(obj, dict):
        for k, v in obj.items():
            out += _leaves(v, (*path, k))
    elif isinstance(obj, list) and len(obj) <= 8:  # long arrays: a few elements, not all
        for i, v in enumerate(obj):
            out += _leaves(v, (*path, i))
    elif isinstance(obj, list):
        for i in (0, 1, len(obj) // 2, len(obj) - 1):
            out.append((*path, i))
    return out


def _get(obj: Any, path: tuple) -> Any:
    for p in path:
        obj = obj[p]
    return obj


def _set(obj: Any, path: tuple, value: Any) -> None:
    _get(obj, path[:-1])[path[-1]] = value


def _drop(obj: Any, path: tuple) -> None:
    parent = _get(obj, path[:-1])
    del parent[path[-1]]


def _new_value(old: Any, rng: np.random.Generator, structural: bool) -> Any:
    if structural or rng.random() < 0.6:
        return copy.deepcopy(PATHOLOGICAL[rng.integers(len(PATHOLOGICAL))])
    if isinstance(old, bool) or not isinstance(old, int | float):
        return copy.deepcopy(PATHOLOGICAL[rng.integers(len(PATHOLOGICAL))])
    factor = float(rng.choice([-1.0, 0.0, 0.5, 0.9, 1.1, 2.0, 10.0, 1e3, 1e6]))
    try:
        return type(old)(old * factor) if isinstance(old, float) else int(old * factor)
    except OverflowError:  # an earlier mutation made it a 400-digit integer
        return old


def _text_mutation(text: str, rng: np.random.Generator) -> tuple[bytes, str]:
    raw = text.encode()
    choice = int(rng.integers(6))
    if choice == 0:
        cut = int(rng.integers(len(raw)))
        return raw[:cut], f"truncated at byte {cut}"
    if choice == 1:
        return b"\xef\xbb\xbf" + raw, "UTF-8 byte-order mark"
    if choice == 2:
        at = int(rng.integers(len(raw)))
        return raw[:at] + bytes(rng.integers(0, 256, 8, dtype=np.uint8)) + raw[at:], "8 bytes"
    if choice == 3:
        return raw.replace(b"0.", b"1" * 5001 + b".", 1), "a number of 5001 digits"
    if choice == 4:
        depth = int(rng.choice([50, 5000, 100_000]))
        return raw.replace(b"[", b"[" * depth, 1).replace(b"]", b"]" * depth, 1), f"depth {depth}"
    return b"", "empty file"


def mutate(kind: str, base: dict, rng: np.random.Generator, quick: bool) -> Case:
    """One mutant of ``base`` (a scene's TOML dict or a plan's JSON dict)."""
    dumps = dumps_toml if kind == "scene" else (lambda d: json.dumps(d, indent=1))
    if rng.random() < 0.2:
        data, what = _text_mutation(dumps(base), rng)
        return Case(kind, data, what)
    data = copy.deepcopy(base)
    paths = _leaves(data)
    for _ in range(int(rng.choice([1, 1, 1, 2, 3]))):
        path = paths[int(rng.integers(len(paths)))]
        key = next((p for p in reversed(path) if isinstance(p, str)), "")
        protected = quick and (key in STRUCTURAL or path[0] in ("bounds", "obstacles"))
        try:
            if rng.random() < 0.15 and not (quick and path[0] in ("bounds", "obstacles")):
                _drop(data, path)
                what = f"dropped {'.'.join(map(str, path))}"
            else:
                value = _new_value(_get(data, path), rng, protected and key in STRUCTURAL)
                _set(data, path, value)
                what = f"{'.'.join(map(str, path))} = {str(value)[:30]}"
        except (KeyError, IndexError, TypeError):  # an earlier mutation moved the path
            continue
    try:
        text = dumps(data)
    except (TypeError, ValueError):  # our writer cannot write it (e.g. a dict in a list)
        text = dumps(base)
        what = "unchanged"
    return Case(kind, text.encode(), what)


def run_cli(argv: list[str]) -> tuple[int, str, str, float]:
    """``doorway argv`` in this process: (exit code, stdout, stderr, seconds)."""
    out, err = io.StringIO(), io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = cli.main(argv)
        except SystemExit as exc:  # argparse
            rc = int(exc.code or 0)
    return rc, out.getvalue(), err.getvalue(), time.perf_counter() - t0


def check_case(case: Case, folder: Path, scene_file: Path) -> tuple[int | None, list[str]]:
    """Run ``case`` through the CLI: (exit code, the contract violations, empty when kept)."""
    if case.kind == "scene":
        path = folder / "mutant.toml"
        path.write_bytes(case.data)
        out = folder / "mutant-plan.json"
        out.unlink(missing_ok=True)
        argv = ["plan", str(path), "-o", str(out)]
    else:
        path = folder / "mutant.json"
        path.write_bytes(case.data)
        argv = ["verify", str(scene_file), str(path)]
    try:
        rc, _, err, seconds = run_cli(argv)
    except Exception as exc:  # a traceback: the contract's first rule
        return None, [f"{case.what}: raised {exc!r}"]
    problems = []
    if seconds > CASE_BOUND_S:
        problems.append(f"{case.what}: took {seconds:.0f} s > {CASE_BOUND_S:g} s")
    if "Traceback" in err:
        problems.append(f"{case.what}: traceback on stderr")
    messages = [ln for ln in err.splitlines() if ": error: " in ln or ": FAILED: " in ln]
    if rc not in (0, 1, 2):
        problems.append(f"{case.what}: exit {rc}")
    elif rc != 0 and len(messages) != 1:
        problems.append(f"{case.what}: exit {rc} with {len(messages)} message lines: {err!r}")
    elif rc == 0 and case.kind == "scene":  # a plan: it must hold in its scene
        vrc, _, verr, _ = run_cli(["verify", str(path), str(out)])
        if vrc != 0:
            problems.append(f"{case.what}: exit 0 but the plan does not verify: {verr!r}")
    return rc, problems


def base_scene(path: Path) -> dict:
    return tomllib.loads(path.read_text(encoding="utf-8"))
