"""doorway simulate: plans executed by the Husky + UR10 in MuJoCo, judged by the metrics."""

import json
import math
from pathlib import Path

import pytest

pytest.importorskip("mujoco")
pytest.importorskip("pink")

from doorway import load_scene, plan, save_plan
from doorway.cli import main
from doorway.planning.planner import with_planner
from doorway.simulation import SimSettings, simulate

HUSKY = Path(__file__).resolve().parents[1] / "examples" / "husky"
KEYS = {
    "success",
    "final_door_angle_deg",
    "goal_error_m",
    "max_base_error_m",
    "max_ee_error_m",
    "collisions",
    "solver_failures",
    "sim_time_s",
    "wall_time_s",
    "real_time_factor",
}

_PLANS: dict = {}

# seed 2 scene-0077 (an omni rectangle's fast push) from 2026-12-22 (session 17) to 2026-12-24:
# with the compliant hold, or with the release at a still door, each alone, its door ended at
# 83.7-83.9 deg instead of 84.0 and the base grazed the panel's edge (0.0 mm) at 17.4-17.9 s.
# The held barriers' gain (ArmSettings.held_barrier_gain, f171a87) keeps the IK's arm on the
# held handle, and both tests below pass again (their strict xfail marks failed from then on)


def husky(name: str):
    if name not in _PLANS:
        scene = load_scene(HUSKY / f"{name}.toml")
        _PLANS[name] = (scene, plan(scene))
    return _PLANS[name]


def test_push_door_is_opened_by_the_arm_and_passed(tmp_path):
    scene, p = husky("husky-push")
    plan_file = tmp_path / "plan.json"
    save_plan(p, plan_file)
    out = tmp_path / "run"
    code = main(["simulate", str(HUSKY / "husky-push.toml"), "--plan", str(plan_file),
                 "-o", str(out), "--no-video"])  # fmt: skip
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics.keys() >= KEYS
    assert code == 0, metrics
    assert metrics["success"] is True
    assert metrics["collisions"] == 0
    assert metrics["final_door_angle_deg"] >= 0.8 * math.degrees(abs(scene.door.swing))
    assert metrics["goal_error_m"] <= 0.15
    assert metrics["max_ee_error_m"] < 0.02  # the grasp held the gripper on the handle
    assert metrics["grasp_time_s"] is not None
    assert (out / "tracking.png").stat().st_size > 0
    assert not (out / "video.mp4").exists()


def test_without_a_grasp_the_door_stays_shut_and_the_run_fails():
    """The door opens only through the arm: without a grasp (the plan clock waits
    ``grasp_wait`` for it, then goes on) only the base bumps it open."""
    import numpy as np

    scene, p = husky("husky-push")
    result = simulate(scene, p, SimSettings(grasp_distance=0.0, tracker="feedforward"))
    m, series = result.metrics, result.series
    assert m["grasp_time_s"] is None
    assert m["paused_s"] >= SimSettings().grasp_wait - 1e-9  # the clock waited for the grasp
    assert m["collisions"] > 0  # the base runs into the panel
    first = m["collision_events"][0]
    assert first["environment"] == "door_panel"
    # until the robot first touches it, the door has not moved
    before = np.interp(first["t_s"] - 0.05, series["t"], series["door"]) - scene.door.closed_angle
    assert abs(math.degrees(before)) < 1.0
    assert first["t_s"] > m["planned_door_window_s"][0] + 1.0  # where the grasped door moved
    assert m["success"] is False


def test_viewer_without_a_display_is_a_clear_error(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["simulate", str(HUSKY / "husky-push.toml"), "--viewer"]) == 2  # a bad option
    assert "needs a display" in capsys.readouterr().err


def test_a_bad_scene_file_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[robot]\ndrive = 'tank'\n")
    assert main(["simulate", str(bad), "--no-video"]) == 2
    assert "error" in capsys.readouterr().err


def _as_preset(name: str):
    """An example Husky scene with its [robot] the husky-ur10 preset (the real 990 x 670 mm box
    instead of the 0.60 m disc that holds it)."""
    import tomllib

    from doorway.scene import parse_scene

    data = tomllib.loads((HUSKY / f"{name}.toml").read_text())
    data["robot"] = {"preset": "husky-ur10"}
    data["name"] = f"{name}-preset"
    scene = parse_scene(data, source=name)
    return scene, plan(scene)


def test_pull_door_is_opened_from_the_front_of_its_face_and_passed():
    """The Husky preset pulls a 0.915 m door holding the handle from in front of its face, lets
    go while the base stands still, and drives round the open panel: no bar change, no paused
    plan clock (before 2026-12-16 the plan held the handle through the panel half way and the
    simulator paused the plan for ~4 s to change bars)."""
    scene, p = _as_preset("husky-pull")
    result = simulate(scene, p, SimSettings())
    m = result.metrics
    assert m["success"] is True, m
    assert m["regrasps"] == 0
    assert m["collisions"] == 0
    assert m["final_door_angle_deg"] >= 0.8 * math.degrees(abs(scene.door.swing))
    assert m["max_ee_error_m"] < 0.02
    assert abs(m["paused_s"]) < 1e-9  # the plan clock never stood still
    (contact,) = p.contacts
    # let go when the contact ends, once the door has stopped (at most release_brake_max on)
    late = m["release_time_s"] - contact.t_end
    assert -0.1 <= late <= SimSettings().release_brake_max + 0.05


def _family_scene(index: int):
    """Scene ``index`` of ``doorway bench --simulate --seed 0`` (the family with the UR10's
    reach), drawn as the bench draws it."""
    from doorway.benchmark import FamilySettings, generate_scenes

    return generate_scenes(index + 1, 0, FamilySettings(arm_reach=True))[index]


@pytest.mark.parametrize(
    "index",
    [
        # a disc robot pulls a 1.15 m door: released while it still turned at ~0.3 rad/s, the
        # panel coasted into the fingers (gripper_b2 on door_panel at 7.9 s on 8aff8c1)
        69,
        # the Husky preset pulls, the base nearly along the panel at the end of the opening:
        # the grasp turned 1.3 rad about the bar put the wrist 1 link on the panel (8aff8c1)
        39,
    ],
    ids=["coasting-door-after-the-release", "husky-wrist-on-a-pulled-panel"],
)
def test_bench_pulls_that_touched_the_panel_now_pass(index):
    """Two pulls of bench --simulate --n 100 --seed 0 that failed before 2026-12-17: the arm's
    barriers now give way to a free door's and the base's own motion, and the grasp turns at
    most 1.0 rad about the bar. Nothing but the gripper on the handle touches anything."""
    scene = _family_scene(index)
    assert scene.door_type == "pull"
    p = plan(scene)
    assert p.status == "solved", p.message
    m = simulate(scene, p, SimSettings()).metrics
    assert m["collisions"] == 0, m["collision_events"]
    assert m["success"] is True, m
    assert m["regrasps"] == 0


@pytest.mark.slow
@pytest.mark.parametrize(
    "index",
    [
        # a disc robot (omni) pushes a 0.85 m door by a handle 8 cm from the latch edge: wrist 1
        # on the wall beside the latch at 10.9 s on 96451e5
        85,
        # the Husky preset pushes a 0.92 m door, handle 7 cm from the latch edge: the same, 6.7 s
        30,
    ],
    ids=["omni-disc-push", "husky-push"],
)
def test_bench_pushes_by_a_handle_near_the_latch_keep_the_wrist_off_the_wall(index):
    """Two pushes of bench --simulate --n 100 --seed 1 that failed before the planner's arm got
    its wrist-1 disc (2026-12-17): the plan keeps it off the walls, and physics agrees."""
    from doorway.benchmark import FamilySettings, generate_scenes

    scene = generate_scenes(index + 1, 1, FamilySettings(arm_reach=True))[index]
    assert scene.door_type == "push"
    assert scene.door.width - scene.door.handle_distance < 0.09
    p = plan(scene)
    assert p.status == "solved", p.message
    m = simulate(scene, p, SimSettings()).metrics
    assert m["collisions"] == 0, m["collision_events"]
    assert m["success"] is True, m


@pytest.mark.slow
@pytest.mark.parametrize(
    ("seed", "index"),
    [
        # a rectangle backs its arm mount past the far jamb while it pushes: the IK took the
        # wall for a capsule standing 5 cm into the doorway, its QP had no solution for 0.5 s
        # and wrist 1 touched the panel (19.6 s on 67c04fa)
        (1, 63),
        # an omni rectangle with its arm mount 0.14 m from its side: the stowed arm stood 0.1 m
        # out of the base and the upper arm touched the wall as the base drove on (17.1 s), with
        # the 100 knots of then (at 50 knots: test_a_fast_push_held_one_period_ahead_...).
        # From the compliant hold (2026-12-22) to the held barriers' gain (2026-12-24) the base
        # grazed the panel's edge (0.0 mm, 18.8 s; see the next test)
        (2, 77),
        # the Husky preset turns towards a pull's handle while the arm reaches: the grip trailed
        # the base by 2.2 cm, the grasp (2 cm) never closed and the base drove into the door
        (2, 76),
    ],
    ids=["ik-walls-as-boxes", "stowed-over-the-base", "grasp-behind-a-turning-base"],
)
def test_bench_runs_the_executor_failed_now_succeed(seed, index):
    """Three runs of bench --simulate --n 100 whose plans were verified and whose execution
    failed before 2026-12-17's executor fixes (seed 2 was not looked at before them)."""
    from doorway.benchmark import FamilySettings, generate_scenes

    scene = generate_scenes(index + 1, seed, FamilySettings(arm_reach=True))[index]
    if (seed, index) == (2, 77):
        scene = with_planner(scene, steps=100)
    p = plan(scene)
    assert p.status == "solved", p.message
    m = simulate(scene, p, SimSettings()).metrics
    assert m["collisions"] == 0, m["collision_events"]
    assert m["success"] is True, m


@pytest.mark.slow
def test_a_fast_push_held_one_period_ahead_is_let_go_on_the_plan():
    """Seed 2 scene-0077 of bench --simulate at the default 50 knots, a known failure until
    2026-12-22: the door lagged its grasp at the end of a fast push (3.6 deg at 0.24 rad/s), was
    let go that short of the plan, and the base touched the panel's edge at 17.9 s. With the IK
    aimed one period ahead while it holds the handle (SimSettings.hold_lookahead) it passes;
    with none it still touches (17.85 s). It grazed again from 2026-12-22 to the held
    barriers' gain of 2026-12-24 (see _PLANS above)."""
    from doorway.benchmark import FamilySettings, generate_scenes

    scene = generate_scenes(78, 2, FamilySettings(arm_reach=True))[77]
    assert scene.planner.steps == 50
    p = plan(scene)
    assert p.status == "solved", p.message
    m = simulate(scene, p, SimSettings()).metrics
    assert m["success"] is True, m


def _husky_915(hinge_y: float):
    """The husky-ur10 preset pushing through a standard 0.915 m door (hinge at ``hinge_y``)."""
    from doorway.scene import parse_scene

    closed = 90.0 if hinge_y < 0 else -90.0
    data = {
        "name": f"husky-push-915{'-mirror' if hinge_y > 0 else ''}",
        "robot": {"preset": "husky-ur10"},
        "door": {"hinge": [0.0, hinge_y], "closed_angle_deg": closed, "open_angle_deg": -closed,
                 "width": 0.915, "handle_distance": 0.84},
        "start": {"pose": [-2.4, 0.0, 0.0]},
        "goal": {"pose": [2.4, 0.0, 0.0]},
        "planner": {"duration": 24.0, "steps": 120},
    }  # fmt: skip
    return parse_scene(data, source="test")


@pytest.mark.slow
@pytest.mark.parametrize("hinge_y", [-0.4575, 0.4575], ids=["hinge-minus-y", "hinge-plus-y"])
def test_the_husky_preset_pushes_through_a_standard_door(hinge_y):
    """The real footprint (990 x 670 mm box) through a 0.915 m door: nothing but the gripper
    touches the door or the walls."""
    scene = _husky_915(hinge_y)
    p = plan(scene)
    assert p.status == "solved", p.message
    result = simulate(scene, p, SimSettings())
    m = result.metrics
    assert m["success"] is True, m
    assert m["collisions"] == 0
    assert m["final_door_angle_deg"] >= 0.8 * math.degrees(abs(scene.door.swing))
    assert m["goal_error_m"] <= 0.15


@pytest.mark.slow
def test_the_hold_lookahead_lowers_the_grasp_force_and_keeps_the_held_door_on_the_plan():
    """While the handle is held the IK aims for the base one period ahead: the grasp's force
    falls (husky-pull p95 135 N without, 80 N with it), and the held door stays on the plan.
    Two periods (35 N) let the door trail the plan by 3-5 deg: scene-0027 of bench --simulate
    --n 100 --seed 0, a push, then grazed the panel with the base at 18.4 s (2026-12-22)."""
    from doorway.benchmark import FamilySettings, generate_scenes
    from doorway.faults import Faults

    scene, p = husky("husky-pull")
    without = simulate(scene, p, SimSettings(hold_lookahead=0.0)).metrics
    default = simulate(scene, p, SimSettings()).metrics
    assert default["success"] is True, default
    assert default["grasp_force_n_p95"] < 0.8 * without["grasp_force_n_p95"]

    scene = generate_scenes(28, 0, FamilySettings(arm_reach=True))[27]
    assert scene.name == "scene-0027" and scene.door_type == "push"
    p = plan(scene)
    assert p.status == "solved", p.message
    m = simulate(scene, p, SimSettings(faults=Faults(seed=3))).metrics
    assert m["collisions"] == 0, m["collision_events"]
    assert m["success"] is True, m
