"""Faults (doorway.faults): parsed with errors that name them, applied to the simulated world
only, and measured in MuJoCo: the closer's timing, the delayed commands, the grasp's slip."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from doorway.benchmark import fault_table, plot_faults
from doorway.exceptions import UsageError
from doorway.faults import (
    KINDS,
    Faults,
    closer_for,
    closing_time,
    fault_groups,
    magnitude,
    parse_fault,
    parse_faults,
)
from doorway.scene import load_scene, parse_scene
from fuzzing import run_cli

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
HUSKY_PULL = EXAMPLES / "husky" / "husky-pull.toml"


# ---- parsing ---------------------------------------------------------------------------------


def test_a_label_parses_back_into_the_same_faults():
    f = Faults(noise_position=0.02, noise_heading=0.035, hinge_offset=0.03, hinge_rotation=0.035,
               handle_offset=0.02, damping_scale=3.0, closer_time=5.0, slip_force=60.0, delay=2,
               wheel_slip=0.1)  # fmt: skip
    assert parse_faults(f.label.split()) == f
    assert Faults().label == "nominal" and Faults(seed=4).nominal
    assert not f.nominal


def test_one_noise_value_is_both_sigmas_and_a_missing_hinge_angle_is_zero():
    assert parse_fault("noise=0.02") == {"noise_position": 0.02, "noise_heading": 0.02}
    assert parse_fault("hinge=0.03") == {"hinge_offset": 0.03, "hinge_rotation": 0.0}


def test_groups_are_nominal_then_one_per_token_and_know_their_magnitude():
    groups = fault_groups(["noise=0.01", "noise=0.02,0.035", "delay=2"])
    assert [magnitude(g) for g in groups] == [
        ("nominal", 0.0), ("noise", 0.01), ("noise", 0.02), ("delay", 2.0)
    ]  # fmt: skip


@pytest.mark.parametrize(
    ("token", "named"),
    [
        ("nois=0.1", "'nois' is not a fault; did you mean 'noise'"),
        ("noise", "write noise=VALUES"),
        ("delay=1.5", "'1.5' is not an integer"),
        ("hinge=1", "1 must be in [0, 0.5] m"),
        ("closer=0", "0 must be in [0.5, 120] s"),
        ("noise=1,2,3", "give 1 to 2 comma-separated"),
        ("damping=nan", "nan must be in"),
        ("slip=x", "'x' is not a number [N]"),
    ],
)
def test_a_bad_fault_names_its_key_and_value(token, named):
    with pytest.raises(UsageError) as err:
        parse_fault(token)
    assert named in str(err.value)
    assert err.value.exit_code == 2


def test_a_factor_out_of_range_is_named_without_a_unit():
    with pytest.raises(UsageError) as err:
        parse_fault("wheel_slip=1.5")
    assert str(err.value) == "--faults wheel_slip=1.5: 1.5 must be in [0, 0.9]"


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["simulate", str(HUSKY_PULL), "--delay", "-1"], "--delay -1: -1 must be in [0, 50]"),
        (["simulate", str(HUSKY_PULL), "--closer", "abc"], "--closer abc: 'abc' is not a num"),
        (["bench", "--n", "2", "--faults", "noise=0.1"], "give --simulate too"),
        (["bench", "--n", "2", "--simulate", "--faults", "wheel=0.1"], "did you mean 'wheel_slip'"),
        # a token that is no fault, or a group given twice, would overwrite the other's rows
        (
            ["bench", "--n", "2", "--simulate", "--faults", "delay=0"],
            "'delay=0' is no fault (the nominal runs are always included); give a level that is "
            "one, e.g. delay=1",
        ),
        (
            ["bench", "--n", "2", "--simulate", "--faults", "noise=0.02", "noise=0.02,0.02"],
            "'noise=0.02,0.02' is the same group as 'noise=0.02'",
        ),
        (["bench", "--n", "2", "--simulate", "--replan", "on,maybe"], "'maybe' is not one of them"),
        (["bench", "--n", "2", "--simulate", "--replan", "on,on"], "each once"),
        (["simulate", str(HUSKY_PULL), "--replan", "yes"], "invalid choice: 'yes'"),
        (["simulate", str(HUSKY_PULL), "--latency", "51"], "--latency 51 must be in [0, 50]"),
        (
            ["simulate", str(HUSKY_PULL), "--latency", "two"],
            "--latency: invalid value: 'two' (give a whole number of control periods, or auto)",
        ),
        (["bench", "--n", "2", "--latency", "known"], "--latency known acts on execution"),
        (["bench", "--n", "2", "--simulate", "--latency", "yes"], "invalid choice: 'yes'"),
        (
            ["bench", "--n", "2", "--simulate", "--latency", "known", "--faults", "noise=0.02"],
            "--latency known compensates a delay fault's latency; give one too",
        ),
    ],
)
def test_bad_fault_options_exit_2_naming_them(argv, named, tmp_path):
    rc, _, err, _ = run_cli([*argv, *(["-o", str(tmp_path)] if argv[0] == "bench" else [])])
    assert rc == 2, err
    assert named in err


def test_a_fault_with_only_its_second_value_set_is_that_fault_not_nominal():
    assert magnitude(Faults(hinge_rotation=0.035)) == ("hinge", 0.0)
    assert magnitude(Faults(noise_heading=0.05)) == ("noise", 0.0)
    assert magnitude(Faults(delay=2)) == ("delay", 2.0)
    assert magnitude(Faults(seed=7)) == ("nominal", 0.0)


# ---- the world that is simulated -------------------------------------------------------------


def test_a_handle_offset_that_leaves_the_panel_either_way_is_refused_naming_it():
    scene = load_scene(HUSKY_PULL)  # a 0.915 m panel, the handle 0.845 m from the hinge
    moved = Faults(handle_offset=0.3, seed=1).world_scene(scene).door.handle_distance
    assert moved == pytest.approx(0.545)  # towards the free edge it would leave: the other way
    middle = replace(scene, door=replace(scene.door, width=0.8, handle_distance=0.4))
    with pytest.raises(UsageError, match=r"handle=0.4: the handle 0.4 m from the hinge of a 0.8"):
        Faults(handle_offset=0.4).world_scene(middle)


def test_the_hinge_fault_moves_the_door_and_wall_by_its_magnitude_and_nothing_else():
    scene = load_scene(HUSKY_PULL)
    for seed in range(5):
        true = Faults(hinge_offset=0.03, hinge_rotation=0.035, seed=seed).world_scene(scene)
        moved = math.dist(true.door.hinge, scene.door.hinge)
        assert moved == pytest.approx(0.03, abs=1e-12)
        turn = true.door.closed_angle - scene.door.closed_angle
        assert abs(turn) == pytest.approx(0.035, abs=1e-12)
        # the rest of the world, the robot's start and goal are where the scene says
        assert (true.start, true.goal, true.obstacles, true.robot) == (
            scene.start, scene.goal, scene.obstacles, scene.robot
        )  # fmt: skip
        assert true.door.swing == scene.door.swing and true.door.width == scene.door.width


def test_the_hinge_fault_draws_its_directions_from_the_seed():
    scene = load_scene(HUSKY_PULL)
    hinges = {Faults(hinge_offset=0.03, seed=s).world_scene(scene).door.hinge for s in range(6)}
    assert len(hinges) == 6
    again = Faults(hinge_offset=0.03, seed=3).world_scene(scene).door.hinge
    assert again == Faults(hinge_offset=0.03, seed=3).world_scene(scene).door.hinge


def test_handle_damping_and_closer_faults_change_the_simulated_door_only():
    scene = load_scene(HUSKY_PULL)
    d = scene.door
    assert Faults().world_scene(scene) is scene
    true = Faults(handle_offset=0.04, seed=1).world_scene(scene).door
    assert abs(true.handle_distance - d.handle_distance) == pytest.approx(0.04)
    true = Faults(damping_scale=3.0).world_scene(scene).door
    assert (true.damping, true.friction) == pytest.approx((3 * d.damping, 3 * d.friction))
    true = Faults(closer_time=5.0).world_scene(scene).door
    assert true.closer_stiffness > 0 and true.damping >= d.damping


def test_the_closers_time_is_its_own_ode_s():
    k, c = closer_for(5.0, 20.0, 0.9, 0.04, 2.0, 1.0)
    inertia = 20.0 * (0.9**2 + 0.04**2) / 12 + 20.0 * 0.45**2
    assert closing_time(k, c, inertia, 1.0) == pytest.approx(5.0, rel=2e-3)
    # the spring latches: at 12 deg it beats the friction twice over
    assert k * math.radians(12.0) == pytest.approx(2.0, rel=1e-9)
    # a door its own damping slows beyond the time keeps its damping
    assert closer_for(1.0, 20.0, 0.9, 0.04, 200.0, 1.0)[1] == 200.0


mujoco = pytest.importorskip("mujoco")


def _released_at_90(scene, steps: int):
    from doorway.world import World

    world = World(scene, physics=Faults(closer_time=5.0).world_scene(scene))
    world.set_base_pose(scene.start.x, scene.start.y, scene.start.heading)  # out of the sweep
    world.data.qpos[world.door_qpos] = math.copysign(math.radians(90.0), scene.door.swing)
    mujoco.mj_forward(world.model, world.data)
    angles = []
    for _ in range(steps):
        mujoco.mj_step(world.model, world.data)
        angles.append(abs(float(world.data.qpos[world.door_qpos])))
    return world, np.array(angles)


def test_a_closer_fault_closes_the_released_door_from_90_to_12_deg_in_its_time_in_mujoco():
    scene = load_scene(HUSKY_PULL)
    world, angles = _released_at_90(scene, 4000)  # 8 s
    t12 = (np.argmax(angles <= math.radians(12.0)) + 1) * world.model.opt.timestep
    assert angles[-1] <= math.radians(12.0)
    assert t12 == pytest.approx(5.0, rel=0.1)  # MuJoCo's door against the closer's ODE
    # the planner's world is unchanged: the belief keeps no closer
    assert world.scene.door.closer_stiffness == 0.0


# ---- [door] physics keys ---------------------------------------------------------------------


def _door_scene(**door):
    data = load_scene(HUSKY_PULL).to_toml_dict()
    data["door"] |= door
    return parse_scene(data)


def test_door_physics_keys_reach_the_simulated_hinge_and_round_trip():
    from doorway.world import World

    scene = _door_scene(mass=30.0, damping=4.0, friction=0.5, closer_stiffness=8.0)
    d = scene.door
    assert (d.mass, d.damping, d.friction, d.closer_stiffness) == (30.0, 4.0, 0.5, 8.0)
    assert parse_scene(scene.to_toml_dict()) == scene
    m = World(scene).model
    j = m.joint("door_hinge").id
    assert m.dof_damping[m.jnt_dofadr[j]] == pytest.approx(4.0)
    assert m.dof_frictionloss[m.jnt_dofadr[j]] == pytest.approx(0.5)
    assert m.jnt_stiffness[j] == pytest.approx(8.0)
    assert m.body("door").mass[0] == pytest.approx(30.0)
    # defaults leave the file as it was
    assert "mass" not in load_scene(HUSKY_PULL).to_toml_dict()["door"]


@pytest.mark.parametrize(
    ("key", "value", "why"),
    [
        ("mass", 0.0, "must be > 0 kg"),
        ("damping", -1.0, "must be >= 0 N m s/rad"),
        ("friction", "a", "must be a number [N m]"),
        ("closer_stiffness", 1e4, "at most 500 N m/rad"),
    ],
)
def test_a_bad_door_physics_key_is_named(key, value, why):
    from doorway.exceptions import SceneError

    with pytest.raises(SceneError) as err:
        _door_scene(**{key: value})
    assert f"[door] {key}" in str(err.value) or key in str(err.value)
    assert why in str(err.value)


# ---- the loop under faults -------------------------------------------------------------------


@pytest.fixture(scope="module")
def husky_pull():
    from doorway import plan

    scene = load_scene(HUSKY_PULL)
    return scene, plan(scene)


def test_delayed_commands_reach_the_actuators_that_many_periods_late(husky_pull):
    from doorway.simulation import SimSettings, _Run

    scene, p = husky_pull
    run = _Run(scene, p, SimSettings(faults=Faults(delay=3, wheel_slip=0.25)))
    held = run.world.data.ctrl[run.world.arm_act].copy()  # the stowed arm's targets
    drive, arm = [], []
    for k in range(8):
        run.u = (0.1 * (k + 1), 0.0) if p.drive == "unicycle" else (0.1 * (k + 1), 0.0, 0.0)
        run.q_arm = np.full(6, 0.01 * k)
        run._actuate()
        ctrl = run.world.data.ctrl
        drive.append(ctrl[run.world.drive_act][0])
        arm.append(ctrl[run.world.arm_act].copy())
    assert drive[:3] == pytest.approx(np.zeros(3))  # nothing arrived yet
    assert drive[3:] == pytest.approx(0.75 * 0.1 * np.arange(1, 6))  # k - 3, less the slip
    assert np.abs(held).max() > 0.1
    for q in arm[:3]:  # the servos hold what they had, not this period's targets
        assert q == pytest.approx(held)
    assert [q[0] for q in arm[3:]] == pytest.approx(0.01 * np.arange(0, 5))


class _ScriptedSupervisor:
    """Switches the grasp as ``script`` says at each period (True: close, False: open)."""

    def __init__(self, world, script):
        self.world, self.script, self.k = world, script, 0

    def step(self, t, pose, door, planned):
        if self.k in self.script:
            self.world.set_grasp(self.script[self.k], 1)
        self.k += 1


@pytest.mark.parametrize(
    ("delay", "script", "expected"),
    [
        (0, {0: True, 3: False}, [1, 1, 1, 0, 0, 0]),
        (2, {0: True, 3: False}, [0, 0, 1, 1, 1, 0]),
        # opened again while the closing is still on its way: both arrive, in order
        (2, {0: True, 1: False}, [0, 0, 1, 0, 0, 0]),
    ],
)
def test_the_grippers_command_is_delayed_with_the_others(husky_pull, delay, script, expected):
    """A grasp the supervisor closes (or opens) takes effect ``delay`` periods later, as the
    arm's joint targets do; without a delay at once."""
    from doorway.simulation import SimSettings, _Run

    scene, p = husky_pull
    run = _Run(scene, p, SimSettings(faults=Faults(delay=delay)))
    run.supervisor = _ScriptedSupervisor(run.world, script)
    states = []
    for k in range(6):
        run._supervise(k * run.dt, np.zeros(3), 0.0, 0.0)
        run._actuate()
        states.append(int(run.world.grasped))
    assert states == expected


def test_the_pose_fused_with_odometry_is_the_true_pose_without_noise_and_filters_noise(
    husky_pull,
):
    import mujoco

    from doorway.simulation import SimSettings, _Run

    scene, p = husky_pull
    run = _Run(scene, p, SimSettings())
    world, rng = run.world, np.random.default_rng(0)
    for k in range(50):  # the base moved by hand, no noise: the estimate follows it exactly
        world.data.qpos[world.base_qpos] += (0.01, -0.004, 0.02 * math.sin(k))
        mujoco.mj_forward(world.model, world.data)
        assert run._fuse(world.base_pose()) == pytest.approx(world.base_pose(), abs=1e-12)
    sigma, errors = 0.02, []
    for _ in range(4000):  # standing still, white noise: sqrt((1 - a) / (1 + a)) of sigma left
        noisy = world.base_pose() + rng.normal(0.0, sigma, 3)
        errors.append(run._fuse(noisy) - world.base_pose())
    left = np.std(np.array(errors)[500:], axis=0) / sigma
    a = SimSettings().pose_filter
    assert 0.0 < a < 1.0
    assert left == pytest.approx(np.full(3, math.sqrt((1 - a) / (1 + a))), rel=0.15)
    raw = _Run(scene, p, SimSettings(pose_filter=0.0))
    raw._fuse(world.base_pose())
    assert raw._fuse(world.base_pose() + 0.05) == pytest.approx(world.base_pose() + 0.05)


@pytest.mark.slow
def test_a_grasp_that_slips_is_grasped_again_then_given_up_cleanly(husky_pull):
    from doorway.simulation import SimSettings, simulate

    scene, p = husky_pull
    # husky-pull's grasp carries ~60 N (median) while it pulls: 20 N slips at every grasp
    m = simulate(scene, p, SimSettings(faults=Faults(slip_force=20.0), max_slips=2)).metrics
    assert m["slips"] == 3  # two grasps again, the third slip gives up
    assert not m["success"]
    assert m["faults"] == "slip=20"
    # cleanly: the base stopped where it was (before 2026-12-22 it drove on into the panel)
    assert m["gave_up_s"] == pytest.approx(m["slip_times_s"][-1], abs=0.05)
    assert m["collisions"] == 0, m["collision_events"]
    assert m["sim_time_s"] <= m["gave_up_s"] + SimSettings().give_up_time + 0.1


@pytest.mark.slow
def test_the_pull_of_the_grasp_closing_is_not_a_slip(husky_pull):
    """The equality pulls the bar into the gripper when it closes (732 N on the first physics
    step of husky-pull's grasp): a slip limit above the held load is never reached. Before
    slip_settle every run with a slip limit under ~700 N slipped as it grasped."""
    from doorway.simulation import SimSettings, simulate

    scene, p = husky_pull
    m = simulate(scene, p, SimSettings(faults=Faults(slip_force=300.0))).metrics
    assert m["grasp_force_n_max"] < 300.0
    assert m["slips"] == 0
    assert m["success"] is True, m


def test_the_fault_table_and_figure_of_a_sweep(tmp_path):
    rows = []
    for fault, kind, level, ok in [("nominal", "nominal", 0.0, [1, 1]),
                                   ("noise=0.01,0.01", "noise", 0.01, [1, 0]),
                                   ("noise=0.02,0.02", "noise", 0.02, [0, 0]),
                                   ("delay=2", "delay", 2.0, [1, 1])]:  # fmt: skip
        for i, s in enumerate(ok):
            rows.append({"scene": f"s{i}", "fault": fault, "fault_kind": kind,
                         "fault_level": level, "replan": "off", "verified": True,
                         "success": bool(s), "slips": 0})  # fmt: skip
    lines = fault_table(rows)
    assert lines[4].startswith("| nominal | off | 2 | 2 | 2 | 100 %")
    assert any(line.startswith("| noise=0.02,0.02 | off | 2 | 2 | 0 | 0 %") for line in lines)
    path = plot_faults(rows, tmp_path / "faults.png")
    assert path.stat().st_size > 10_000
    assert set(KINDS) >= {"noise", "delay"}
    assert replace(Faults(), delay=2).label == "delay=2"


# ---- the verifier's closer rule --------------------------------------------------------------


def test_a_door_closer_fails_a_plan_that_lets_go_with_the_base_in_the_sweep(husky_pull):
    from doorway.verify import check_closer, verify

    scene, p = husky_pull
    assert check_closer(scene, p)[0].ok  # no closer: nothing closes
    closer = replace(scene, door=replace(scene.door, closer_stiffness=9.5))
    check = next(c for c in verify(closer, p).checks if c.name == "closer")
    assert not check.ok and "keep a contact" in check.detail
    assert check.time_s is not None and check.time_s >= p.contacts[-1].t_end - 1e-9
    # held to the plan's end, the door closes behind a base at the goal: clear of the sweep
    held = replace(p, contacts=(replace(p.contacts[-1], t_end=float(p.t[-1])),))
    assert check_closer(closer, held)[0].ok


# ---- the hand's camera: the handle seen close up ------------------------------------------


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_sensed_handle_puts_the_belief_on_the_real_bar(seed):
    from doorway.world import World

    scene = load_scene(HUSKY_PULL)
    # a pure turn about the hinge: the correction is the turn and the bar stays where it was
    faults = Faults(hinge_rotation=0.035, seed=seed)
    true = faults.world_scene(scene)
    world = World(scene, physics=true)
    mujoco.mj_forward(world.model, world.data)
    raw = world.door_angle()
    correction = world.sense_handle(1, raw)
    assert correction == pytest.approx(true.door.closed_angle - scene.door.closed_angle, abs=1e-9)
    assert world.handle_shift[1] == pytest.approx(np.zeros(3), abs=1e-9)
    # a moved hinge and handle too: the belief's bar lands on the real one
    true = Faults(hinge_offset=0.03, hinge_rotation=0.035, handle_offset=0.02,
                  seed=seed).world_scene(scene)  # fmt: skip
    world = World(scene, physics=true)
    mujoco.mj_forward(world.model, world.data)
    raw = world.door_angle()
    correction = world.sense_handle(1, raw)
    p, _ = world.handle_pose(raw + correction, 0.0, 1)
    assert p == pytest.approx(world.handle_position(1), abs=1e-9)
    assert abs(correction) < 0.1


def test_a_delay_beyond_the_estimates_reach_is_warned_of(tmp_path):
    """--latency auto (the default) finds at most LatencySettings.max_periods (10): a longer
    --delay is said before the run. (The run is stopped by a bad -o: its metrics.json is a
    folder.)"""
    (tmp_path / "run" / "metrics.json").mkdir(parents=True)
    argv = ["simulate", str(HUSKY_PULL), "--delay", "12", "-o", str(tmp_path / "run")]
    rc, _, err, _ = run_cli(argv)
    assert rc == 2 and "cannot be written" in err
    assert "--delay 12 is beyond the 10 control periods the latency estimate" in err
    assert "give --latency 12" in err
    rc, _, err, _ = run_cli([*argv, "--latency", "12"])
    assert rc == 2 and "latency estimate" not in err
