"""Issue 14, items 4-10: no hang, no traceback, one exit-code rule, honest reports.

Every test here runs the CLI in this process (``fuzzing.run_cli``): a traceback is an exception
that escapes ``doorway.cli.main`` and fails the test.
"""

from __future__ import annotations

import contextlib
import json
import re
import signal
from pathlib import Path

import numpy as np
import pytest

from doorway import load_scene
from doorway import scene as scene_module
from doorway.benchmark import plot_benchmark, summary_markdown
from doorway.exceptions import PlanFileError, SceneError
from doorway.plan import load_plan, save_plan
from doorway.planning.planner import plan as make_plan
from doorway.scene import parse_scene
from fuzzing import run_cli

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
PUSH_LEFT = EXAMPLES / "push-left.toml"


def _scene_text(edit: str, after: str) -> str:
    """push-left's text with ``edit`` put in the line after the one that starts with ``after``
    (which is dropped)."""
    lines = PUSH_LEFT.read_text().splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.startswith(after))
    return "\n".join([*lines[:i], edit, *lines[i + 1 :]]) + "\n"


def _one_message(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ": error: " in ln or ": FAILED: " in ln]
    assert len(lines) == 1, err
    return lines[0]


# ---- item 4: values that cannot be physical, obstacle counts past the limit ----------------


@pytest.mark.parametrize(
    ("edit", "after", "key", "limit"),
    [
        ("max_speed = 1e160", "max_speed", "max_speed", "10 m/s"),
        ("max_turn_rate = 500.0", "max_turn_rate", "max_turn_rate", "20 rad/s"),
        ("extent = 1e300", "extent", "[wall] extent", "1000 m"),
        ("pose = [-1.8, 0.0, 1e300]", "pose = [-1.8", "[start] pose", "3600 deg"),
        ("duration = 1e9", "duration", "[planner] duration", "3600 s"),
        ("hinge = [1e5, -0.5]", "hinge", "[door] hinge", "1000 m"),
    ],
)
def test_values_that_cannot_be_physical_are_refused(tmp_path, edit, after, key, limit):
    path = tmp_path / "scene.toml"
    path.write_text(_scene_text(edit, after))
    rc, _, err, seconds = run_cli(["plan", str(path)])
    assert rc == 2 and seconds < 5.0
    message = _one_message(err)
    assert key in message and "physical range" in message and limit in message, message


def test_the_physical_limits_admit_every_example():
    for f in sorted(EXAMPLES.rglob("*.toml")):
        load_scene(f)
    assert (
        scene_module.PHYSICAL_LIMITS["max_speed"][0] >= 2.0
    )  # a fast real base (~2 m/s) still passes


def test_too_many_obstacles_are_refused_at_once(tmp_path):
    rng = np.random.default_rng(0)
    discs = "".join(
        f"\n[[obstacles]]\ncenter = [{x:.3f}, {y:.3f}]\nradius = 0.05\n"
        for x, y in rng.uniform(50.0, 60.0, (2000, 2))
    )
    path = tmp_path / "scene.toml"
    path.write_text(PUSH_LEFT.read_text().replace("[bounds]", "[unused]").split("[unused]")[0])
    path.write_text(path.read_text() + discs)
    rc, _, err, seconds = run_cli(["plan", str(path)])
    assert rc == 2 and seconds < 5.0  # was: > 400 s of silent compiling
    message = _one_message(err)
    assert (
        "[[obstacles]]" in message
        and str(scene_module.MAX_OBSTACLES) in message
        and "2000" in message
    )


# ---- item 5: pathological numbers and nesting in scene and plan files -----------------------

PATHOLOGICAL_NUMBERS = {
    "400 digits": "1" + "0" * 400,
    "5001 digits": "1" + "0" * 5001,
}


@pytest.mark.parametrize("what", [*PATHOLOGICAL_NUMBERS, "nested 100k deep"])
def test_pathological_scene_numbers_exit_2_with_one_line(tmp_path, what):
    if what == "nested 100k deep":
        text = _scene_text("reach = " + "[" * 100_000 + "]" * 100_000, "reach")
    else:
        text = _scene_text(f"max_speed = {PATHOLOGICAL_NUMBERS[what]}", "max_speed")
    path = tmp_path / "scene.toml"
    path.write_text(text)
    rc, _, err, _ = run_cli(["plan", str(path)])
    assert rc == 2
    assert len(_one_message(err)) < 400  # the number is not printed in full


@pytest.mark.parametrize("what", [*PATHOLOGICAL_NUMBERS, "nested 100k deep"])
def test_pathological_plan_numbers_exit_2_with_one_line(solved, tmp_path, what):
    _, plan = solved("push-left")
    save_plan(plan, tmp_path / "plan.json")
    text = (tmp_path / "plan.json").read_text()
    bad = PATHOLOGICAL_NUMBERS.get(what, "[" * 100_000 + "]" * 100_000)
    text = re.sub(r'"solve_time_s": [^,]+', f'"solve_time_s": {bad}', text)
    (tmp_path / "bad.json").write_text(text)
    rc, _, err, _ = run_cli(["verify", str(PUSH_LEFT), str(tmp_path / "bad.json")])
    assert rc == 2
    assert len(_one_message(err)) < 400
    arrays = json.loads((tmp_path / "plan.json").read_text())
    arrays["x"][3] = 10**400  # a 400-digit integer inside an array
    (tmp_path / "bad.json").write_text(json.dumps(arrays))
    rc, _, err, _ = run_cli(["verify", str(PUSH_LEFT), str(tmp_path / "bad.json")])
    assert rc == 2 and "x" in _one_message(err)


# ---- item 6: one exit-code rule ---------------------------------------------------------------


@pytest.fixture(scope="module")
def plan_files(solved, tmp_path_factory):
    folder = tmp_path_factory.mktemp("plans")
    for name in ("push-left", "pull-omni"):
        save_plan(solved(name)[1], folder / f"{name}.json")
    return folder


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["verify", "{scene}", "{plans}/push-left.json", "--substeps", "0"], "--substeps"),
        (["simulate", "{scene}", "--noise", "-1"], "--noise"),
        (["simulate", "{scene}", "--noise", "nan"], "--noise"),
        (["simulate", "{scene}", "--noise", "inf"], "--noise"),
        (["simulate", "{scene}", "--control-rate", "0"], "--control-rate"),
        (["simulate", "{scene}", "--plan", "{plans}/pull-omni.json", "--no-video"], "drive"),
        (["verify", "{scene}", "{plans}/pull-omni.json"], "drive"),
    ],
)
def test_bad_options_and_foreign_plans_exit_2_naming_them(plan_files, argv, named):
    argv = [a.format(scene=PUSH_LEFT, plans=plan_files) for a in argv]
    rc, _, err, seconds = run_cli(argv)
    assert rc == 2 and seconds < 10.0, err
    assert named in _one_message(err)


def test_argparse_and_bench_n_0_also_exit_2():
    assert run_cli(["bench", "--n", "0"])[0] == 2
    assert run_cli(["plan"])[0] == 2


# ---- item 7: simulate --plan verifies the plan against the scene first -----------------------


def test_simulate_refuses_another_scenes_plan(plan_files):
    rc, _, err, seconds = run_cli(
        ["simulate", str(EXAMPLES / "pull-left.toml"), "--plan", str(plan_files / "push-left.json")]
    )
    assert rc == 2 and seconds < 10.0  # was: 43 s of simulation, then a "robot failure"
    message = _one_message(err)
    assert "'push-left'" in message and "'pull-left'" in message


def test_simulate_refuses_a_failed_plan_as_bad_input(plan_files, tmp_path):
    # before: the plan was verified, then the tracker refused it: exit 1 labelled "error"
    data = json.loads((plan_files / "push-left.json").read_text())
    data.update(status="failed", message="solver stopped")
    failed = tmp_path / "failed.json"
    failed.write_text(json.dumps(data))
    rc, _, err, _ = run_cli(["simulate", str(EXAMPLES / "push-left.toml"), "--plan", str(failed)])
    assert rc == 2
    message = _one_message(err)
    assert "status 'failed' (solver stopped)" in message and "only solved plans" in message


# ---- item 8: failure hints name the blocking constraint --------------------------------------


def _failed(tmp_path: Path, text: str) -> str:
    path = tmp_path / "scene.toml"
    path.write_text(text)
    result = make_plan(load_scene(path))
    assert result.status == "failed"
    return result.message


def test_a_tight_corridor_is_named_as_the_block(tmp_path):
    # start and goal fit (the whole 0.30 m disc, the goal's 5 cm margin), the way does not
    message = _failed(tmp_path, _scene_text("y = [-0.36, 0.36]", "y = [-1.5"))
    assert "[bounds]" in message and "[robot] reach and radius" not in message, message


def test_an_obstacle_blocking_the_doorway_is_named(tmp_path):
    text = PUSH_LEFT.read_text() + "\n[[obstacles]]\ncenter = [-0.6, 0.0]\nradius = 0.25\n"
    message = _failed(tmp_path, text)
    assert "obstacles[0]" in message and "[robot] reach and radius" not in message, message


def test_a_short_reach_is_named(tmp_path):
    message = _failed(tmp_path, _scene_text("reach = [0.36, 0.42]", "reach"))
    assert "[robot] reach" in message and "[bounds]" not in message, message


# ---- item 9: honest reports -------------------------------------------------------------------


def _rows(build: list[float]) -> list[dict]:
    return [
        {
            "scene": f"s{i}",
            "door_type": "push",
            "drive": "unicycle",
            "solved": True,
            "verified": True,
            "solve_time_s": 0.06 + b,
            "build_time_s": b,
            "plan_duration_s": 10.0,
            "duration_lower_bound_s": 8.0,
        }
        for i, b in enumerate(build)
    ]


def test_bench_summary_reports_compile_time_apart():
    from doorway.benchmark import BenchmarkResult, BenchmarkSettings

    rows = _rows([3.0, 0.0, 0.0, 2.5, 0.0])
    text = summary_markdown(BenchmarkResult(rows, BenchmarkSettings(n=5), 10.0))
    assert "solver builds" in text and "5.5 s" in text
    assert "2 of 5 runs paid" in text and "s0" in text and "s3" in text
    assert "without solver builds: p50 60 ms" in text


def test_bench_histogram_counts_whole_scenes(tmp_path, monkeypatch):
    import matplotlib.figure

    figures = []
    real = matplotlib.figure.Figure.savefig

    def keep(fig, *args, **kwargs):
        figures.append(fig)
        return real(fig, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", keep)
    plot_benchmark(_rows([0.0, 0.0, 0.0]), tmp_path / "b.png", baseline=False)
    ax = figures[0].axes[0]
    ticks = [t for t in ax.get_yticks() if ax.get_ylim()[0] <= t <= ax.get_ylim()[1]]
    assert ticks and all(float(t).is_integer() for t in ticks), ticks
    assert "solver builds" in ax.get_title()


def test_simulate_shows_progress(capsys):
    from types import SimpleNamespace

    from doorway import toolchain_cli

    world = SimpleNamespace(
        door_angle=lambda: 0.5, scene=SimpleNamespace(door=SimpleNamespace(closed_angle=0.0))
    )
    assert toolchain_cli.progress_printer(5.0, quiet=True) is None
    show = toolchain_cli.progress_printer(5.0, quiet=False)
    show(0.0, world)
    show(1.0, world)  # before the next update: quiet
    show(5.0, world)
    err = capsys.readouterr().err
    assert "t =   5.0 s of 5.0 s" in err and "t =   1.0 s" not in err and "door +29 deg" in err


# ---- item 10: smaller ones --------------------------------------------------------------------


def test_a_byte_order_mark_is_accepted(solved, tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + PUSH_LEFT.read_bytes())
    assert load_scene(path).robot == load_scene(PUSH_LEFT).robot
    _, plan = solved("push-left")
    save_plan(plan, tmp_path / "plan.json")
    (tmp_path / "bom.json").write_bytes(b"\xef\xbb\xbf" + (tmp_path / "plan.json").read_bytes())
    assert load_plan(tmp_path / "bom.json").n_steps == plan.n_steps


@pytest.fixture
def no_solving(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("the output must be checked before solving")

    monkeypatch.setattr("doorway.planning.planner.plan", refuse)


def test_an_unknown_figure_suffix_is_refused_before_solving(tmp_path, no_solving):
    rc, _, err, _ = run_cli(["plan", str(PUSH_LEFT), "--plot", str(tmp_path / "out.xyz")])
    assert rc == 2 and "--plot" in _one_message(err) and ".png" in err
    assert not (tmp_path / "out.xyz").exists()


def test_an_unwritable_output_is_refused_before_solving(tmp_path, no_solving):
    (tmp_path / "file").write_text("")
    rc, _, err, _ = run_cli(["plan", str(PUSH_LEFT), "-o", str(tmp_path / "file" / "p.json")])
    assert rc == 2 and "-o" in _one_message(err)
    rc, _, err, _ = run_cli(["plan", str(PUSH_LEFT), "-o", str(tmp_path)])  # a directory
    assert rc == 2 and "-o" in _one_message(err)


@pytest.mark.parametrize("status", [1, None, "SOLVED", ["solved"]])
def test_a_plan_status_must_be_solved_or_failed(solved, tmp_path, status):
    _, plan = solved("push-left")
    save_plan(plan, tmp_path / "plan.json")
    data = json.loads((tmp_path / "plan.json").read_text())
    data["status"] = status
    (tmp_path / "plan.json").write_text(json.dumps(data))
    with pytest.raises(PlanFileError, match="status"):
        load_plan(tmp_path / "plan.json")


def test_the_readme_documents_the_cache_and_the_limits():
    readme = (ROOT / "README.md").read_text()
    for needle in (
        "DOORWAY_CACHE",
        "DOORWAY_COMPILE",
        "~/.cache/doorway",
        str(scene_module.MAX_OBSTACLES),
    ):
        assert needle in readme, needle
    for limit, unit in scene_module.PHYSICAL_LIMITS.values():
        assert f"{limit:g} {unit}" in readme, (limit, unit)


def test_scene_errors_stay_one_line_for_huge_values():
    data = load_scene(PUSH_LEFT).to_toml_dict()
    data["robot"]["reach"] = [0.1] * 10_000
    with pytest.raises(SceneError) as info:
        parse_scene(data)
    assert "\n" not in str(info.value) and len(str(info.value)) < 400


# ---- item 3: Ctrl-C during a solve is not swallowed -----------------------------------------


def test_ctrl_c_during_a_solve_stops_the_planner():
    from doorway.planning import solvers

    # as in an interactive shell (a background job starts with SIGINT ignored)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        # CasADi catches the KeyboardInterrupt a signal handler raises inside a solve and
        # reports a failed solve (NonIpopt_Exception_Thrown); the planner's cascade would carry
        # on. Here a handler's exception is swallowed the same way, inside the solve's guard:
        swallowed = contextlib.suppress(KeyboardInterrupt)  # what CasADi does
        with pytest.raises(KeyboardInterrupt), solvers._signals_kept(), swallowed:
            signal.raise_signal(signal.SIGINT)
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored
    finally:
        signal.signal(signal.SIGINT, previous)
