"""The random scene family and the benchmark runner (issue: fast and never-failing planning)."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from doorway.benchmark import (
    COLUMNS,
    FamilySettings,
    duration_lower_bound,
    generate_scenes,
    random_scene,
    robot_kind,
    scene_data,
    write_family_scene,
)
from doorway.cli import main
from doorway.scene import DEFAULT_STEPS, load_scene, parse_scene


@pytest.fixture(scope="module")
def family():
    return generate_scenes(80, seed=3)


def _numbers(scene) -> np.ndarray:
    def walk(v):
        if isinstance(v, dict):
            for k in sorted(v):
                yield from walk(v[k])
        elif isinstance(v, list):
            for x in v:
                yield from walk(x)
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            yield float(v)

    return np.array(list(walk(scene.to_toml_dict())))


def test_generated_scenes_pass_validation_and_round_trip(family, tmp_path):
    for scene in family[:25]:
        again = parse_scene(scene_data(scene), source=scene.name)  # validation runs again
        path = tmp_path / f"{scene.name}.toml"
        write_family_scene(scene, path)
        back = load_scene(path)
        for other in (again, back):  # equal up to the degree <-> radian round trip
            assert other.door_type == scene.door_type and other.robot == scene.robot
            np.testing.assert_allclose(_numbers(other), _numbers(scene), rtol=1e-12, atol=1e-12)


def test_generator_is_seeded():
    a, b = generate_scenes(5, seed=11), generate_scenes(5, seed=11)
    c = generate_scenes(5, seed=12)
    assert a == b
    assert a != c


def test_family_covers_the_categories_the_issue_names(family):
    f = FamilySettings()
    types = {s.door_type for s in family}
    assert types == {"push", "pull"}
    assert {s.robot.drive for s in family} == {"unicycle", "omni"}
    assert any(s.bounds is not None for s in family)
    assert any(s.bounds is None for s in family)
    assert {len(s.obstacles) for s in family} >= {0, 1, 2, 3}
    # both hinge sides: the hinge left or right of the doorway as seen from the start
    sides = set()
    for s in family:
        d = s.door
        to_start = np.array([s.start.x, s.start.y]) - np.array(d.hinge)
        along = np.array([math.cos(d.closed_angle), math.sin(d.closed_angle)])
        sides.add(np.sign(along[0] * to_start[1] - along[1] * to_start[0]))
    assert sides == {-1.0, 1.0}
    assert {robot_kind(s) for s in family} == {"disc", "polygon", "husky-ur10"}
    for s in family:
        r = s.robot
        widths = f.width if r.footprint is None else f.footprint_door_width
        assert widths[0] - 1e-9 <= s.door.width <= widths[1] + 1e-9
        assert s.door.width >= r.passing_width + 2 * r.safety_margin + f.width_slack - 1e-9
        frac = s.door.handle_distance / s.door.width
        assert f.handle_fraction[0] - 1e-9 <= frac <= f.handle_fraction[1] + 1e-9
        if robot_kind(s) == "disc":
            assert f.radius[0] <= r.radius <= f.radius[1]
            assert f.r_min[0] <= r.r_min <= f.r_min[1] and f.r_max[0] <= r.r_max <= f.r_max[1]
        else:  # rectangles of the family's sizes with the UR10 on them, or the preset
            v = np.array(r.footprint)
            length, width = np.ptp(v[:, 0]), np.ptp(v[:, 1])
            if robot_kind(s) == "polygon":
                assert f.footprint_length[0] <= length <= f.footprint_length[1]
                assert f.footprint_width[0] <= width <= f.footprint_width[1]
            assert r.shape.contains(r.arm_mount, margin=f.mount_inset - 1e-9) or (
                robot_kind(s) != "polygon"
            )
        assert s.planner.steps == DEFAULT_STEPS == 50
        d_start = abs(s.side_of_wall((s.start.x, s.start.y)))
        d_goal = abs(s.side_of_wall((s.goal.x, s.goal.y)))
        assert f.start_distance[0] - 1e-9 <= d_start <= f.start_distance[1] + 1e-9
        assert f.goal_distance[0] - 1e-9 <= d_goal <= f.goal_distance[1] + 1e-9


def test_discs_leave_the_straight_lane_through_the_doorway_free(family):
    for s in family:
        mid = np.array(s.door.hinge) + 0.5 * s.door.width * np.array(
            [math.cos(s.door.closed_angle), math.sin(s.door.closed_angle)]
        )
        clear = s.robot.shape.circumradius + s.robot.safety_margin
        for o in s.obstacles:
            assert np.linalg.norm(np.array(o.center) - mid) > s.door.width + clear + o.radius


def test_a_family_that_cannot_be_valid_is_reported():
    impossible = FamilySettings(
        width=(0.5, 0.5),
        width_slack=-10.0,
        radius=(0.4, 0.4),
        polygon_probability=0.0,
        preset_probability=0.0,
    )
    with pytest.raises(Exception, match="rejected 100 draws"):
        random_scene(np.random.default_rng(0), "x", impossible)


def test_small_benchmark_verifies_every_scene(tmp_path, capsys):
    out = tmp_path / "bench"
    code = main(["bench", "--n", "20", "--seed", "0", "-o", str(out), "--workers", "2"])
    text = capsys.readouterr()
    assert code == 0, text.out + text.err
    with (out / "results.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 20
    assert set(COLUMNS) <= set(rows[0])
    assert all(r["verified"] == "true" and r["solved"] == "true" for r in rows)
    for r in rows:
        assert float(r["plan_duration_s"]) >= float(r["duration_strict_lower_bound_s"])
        assert float(r["min_clearance_m"]) >= -0.002
        assert float(r["reach_violation_m"]) <= 0.001
        scene = load_scene(out / "scenes" / f"{r['scene']}.toml")  # replayable files
        assert scene.door_type == r["door_type"]
    assert (out / "benchmark.png").stat().st_size > 10_000
    assert "| default | all | 20 |" in (out / "summary.md").read_text()
    assert {r["contacts"] for r in rows} == {"grasp"}  # every door opened by one grasp


def test_a_benchmark_of_switches_writes_the_key_into_the_pull_scenes_only(tmp_path, capsys):
    out = tmp_path / "bench"
    code = main(["bench", "--n", "6", "--seed", "0", "-o", str(out), "--workers", "1",
                 "--contacts", "switch"])  # fmt: skip
    text = capsys.readouterr()
    assert code in (0, 1), text.out + text.err
    with (out / "results.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    kinds = set()
    for r in rows:
        scene = load_scene(out / "scenes" / f"{r['scene']}.toml")
        pull = scene.door_type == "pull"
        assert scene.planner.contacts == ("switch" if pull else "auto")
        if r["verified"] == "true":
            assert r["contacts"] == ("grasp+grasp" if pull else "grasp")
        kinds.add(scene.door_type)
    assert kinds == {"push", "pull"}
    assert "contacts switch" in (out / "summary.md").read_text()


def test_duration_lower_bound_is_path_over_speed_plus_swing_over_door_rate(examples_dir):
    scene = load_scene(examples_dir / "push-left.toml")
    x, y = np.array([0.0, 3.0, 3.0]), np.array([0.0, 0.0, 4.0])
    expected = 7.0 / scene.robot.max_speed + abs(scene.door.swing) / scene.robot.max_door_rate
    assert duration_lower_bound(scene, x, y) == pytest.approx(expected)


def test_hinge_side_is_seen_from_the_start_facing_the_door(examples_dir):
    from doorway.benchmark import _hinge_side

    # push-left: the robot at x < 0 faces +x, the hinge is at y = -0.5: on its right
    assert _hinge_side(load_scene(examples_dir / "push-left.toml")) == "right"
    assert _hinge_side(load_scene(examples_dir / "push-right.toml")) == "left"
    moved = load_scene(examples_dir / "push-left.toml").transformed(2.0, (1.0, 3.0))
    assert _hinge_side(moved) == "right"


def test_a_repeated_run_reports_the_last_plan_and_keeps_the_first(monkeypatch):
    """run_repeated: the last run's row, the first run's times beside it; a crash in a later
    repeat keeps the first row and says so."""
    from doorway import benchmark

    runs = iter(range(1, 10))

    def numbered(path, solver="auto"):
        k = next(runs)
        if k == 5:
            raise RuntimeError("boom")
        return {"scene": path, "solve_time_s": 0.1 * k, "build_time_s": 0.01 * k,
                "declare_time_s": 0.001 * k, "message": ""}  # fmt: skip

    monkeypatch.setattr(benchmark, "run_one", numbered)
    row = benchmark.run_repeated("s", "auto", 3)
    assert row["solve_time_s"] == pytest.approx(0.3)
    assert (row["first_solve_time_s"], row["first_build_time_s"], row["first_declare_time_s"]) \
        == pytest.approx((0.1, 0.01, 0.001))  # fmt: skip
    row = benchmark.run_repeated("s", "auto", 2)  # runs 4 and 5: the second crashes
    assert row["solve_time_s"] == pytest.approx(0.4) and "repeat 2 crashed" in row["message"]
    row = benchmark.run_repeated("s", "auto", 1)  # run 6 alone
    assert row["solve_time_s"] == pytest.approx(0.6) and "first_solve_time_s" not in row


def test_a_repeated_benchmark_writes_the_first_runs_times(tmp_path, capsys):
    out = tmp_path / "bench"
    code = main(["bench", "--n", "2", "--seed", "0", "-o", str(out), "--workers", "1",
                 "--repeat", "2"])  # fmt: skip
    text = capsys.readouterr()
    assert code == 0, text.out + text.err
    with (out / "results.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 2
    for r in rows:  # the second plan of a scene built nothing: the first one had
        assert float(r["build_time_s"]) == 0.0 and float(r["declare_time_s"]) == 0.0
        assert r["first_solve_time_s"] and r["first_declare_time_s"]
    assert "planned 2 times in its worker" in (out / "summary.md").read_text()
    assert main(["bench", "--simulate", "--repeat", "2", "--n", "1", "-o", str(tmp_path)]) == 2
    assert "--repeat 2" in capsys.readouterr().err


def test_simulate_and_baseline_together_is_a_usage_error(tmp_path, capsys):
    assert main(["bench", "--simulate", "--baseline", "--n", "1", "-o", str(tmp_path)]) == 2
    assert "--simulate and --baseline" in capsys.readouterr().err


@pytest.mark.slow
def test_simulated_benchmark_executes_every_verified_plan(tmp_path, capsys):
    pytest.importorskip("mujoco")
    pytest.importorskip("pink")
    from doorway.benchmark import SIM_COLUMNS

    out = tmp_path / "sim"
    code = main(["bench", "--simulate", "--n", "2", "--seed", "0", "-o", str(out),
                 "--workers", "2", "--faults", "delay=1", "--replan", "on,off"])  # fmt: skip
    capsys.readouterr()
    with (out / "results.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    # every scene nominal and under the fault, replanned and open loop
    assert len(rows) == 8 and set(SIM_COLUMNS) <= set(rows[0])
    assert sorted((r["scene"], r["fault"], r["replan"]) for r in rows) == sorted(
        (s, f, m) for s in {r["scene"] for r in rows} for f in ("nominal", "delay=1")
        for m in ("on", "off")
    )  # fmt: skip
    # the open loop never re-solves; replanned runs re-solve when the base or the door is off
    # the plan (since the late grasp's wait scene-0000's never is)
    assert all(int(r["replans"]) == 0 for r in rows if r["replan"] == "off")
    assert any(int(r["replans"]) > 0 for r in rows if r["replan"] == "on")
    nominal = [r for r in rows if r["fault"] == "nominal"]
    assert code == (0 if all(r["success"] == "true" for r in nominal) else 1)
    assert (out / "faults.png").stat().st_size > 10_000
    summary = (out / "summary.md").read_text()
    assert "| delay=1 | off | 2 |" in summary and "| delay=1 | on | 2 |" in summary
    assert "Re-solves:" in summary
    for r in rows:
        assert r["robot"] in {"disc", "polygon", "husky-ur10"}
        if r["verified"] == "true":  # executed: its outcome is measured
            assert r["door_angle_deg"] != "" and r["goal_error_m"] != ""
            assert float(r["real_time_factor"]) > 0
        if r["success"] == "true":
            assert r["first_contact"] == "-"
            assert float(r["door_angle_deg"]) >= 0.8 * float(r["door_swing_deg"])
    summary = (out / "summary.md").read_text()
    assert "| door type | robot | drive |" in summary and "doorway bench --simulate" in summary


def test_a_dask_cluster_gives_the_rows_local_workers_give(tmp_path, capsys):
    distributed = pytest.importorskip("distributed")
    local, remote = tmp_path / "local", tmp_path / "dask"
    argv = ["bench", "--n", "6", "--seed", "3"]
    assert main([*argv, "-o", str(local), "--workers", "2"]) == 0
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None,
                                  processes=True) as cluster:  # fmt: skip
        assert main([*argv, "-o", str(remote), "--scheduler", cluster.scheduler_address]) == 0
    capsys.readouterr()

    def rows(folder):
        with (folder / "results.csv").open() as fh:
            timed = ("time_s",)  # the times differ from run to run, nothing else may
            return [{k: v for k, v in r.items() if not k.endswith(timed)}
                    for r in csv.DictReader(fh)]  # fmt: skip

    assert rows(remote) == rows(local)
    assert "on the Dask cluster at tcp://" in (remote / "summary.md").read_text()


def test_a_bad_scheduler_address_exits_2_and_an_absent_one_1(tmp_path, capsys, monkeypatch):
    assert main(["bench", "--n", "1", "-o", str(tmp_path), "--scheduler", "localhost"]) == 2
    assert "tcp://HOST:PORT" in capsys.readouterr().err
    pytest.importorskip("distributed")
    monkeypatch.setattr("doorway.benchmark.DASK_TIMEOUT", "2s")
    code = main(["bench", "--n", "1", "-o", str(tmp_path), "--scheduler", "tcp://127.0.0.1:9"])
    assert code == 1
    assert "cannot reach the Dask scheduler" in capsys.readouterr().err
