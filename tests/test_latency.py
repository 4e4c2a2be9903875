"""A robot that knows its command latency aims the tracker and the IK at where the commands
already on their way will have taken the base (SimSettings.latency, a Smith predictor)."""

import math
from dataclasses import replace

import numpy as np
import pytest

from doorway.simulation import predict_base

DT = 0.04


@pytest.mark.parametrize("heading", [0.0, 1.2, -2.5])
def test_a_straight_command_moves_the_base_along_its_heading(heading):
    start = np.array([0.3, -1.0, heading])
    end = predict_base(start, [(0.5, 0.0, 0.0)] * 3, DT)
    step = np.array([0.06 * math.cos(heading), 0.06 * math.sin(heading), 0.0])
    assert end == pytest.approx(start + step)


def test_a_turning_command_follows_its_arc_and_lateral_motion_is_sideways():
    v, w, n = 0.4, 0.8, 10
    end = predict_base([0.0, 0.0, 0.0], [(v, 0.0, w)] * n, DT)
    t = n * DT  # the exact arc of radius v / w
    exact = [v / w * math.sin(w * t), v / w * (1 - math.cos(w * t)), w * t]
    assert end == pytest.approx(exact, abs=1e-12)
    side = predict_base([0.0, 0.0, math.pi / 2], [(0.0, 0.3, 0.0)], DT)
    assert side == pytest.approx([-0.012, 0.0, math.pi / 2], abs=1e-12)
    assert predict_base([1.0, 2.0, 3.0], [], DT) == pytest.approx([1.0, 2.0, 3.0])


def test_the_prediction_is_invariant_under_rigid_motions_of_the_plane():
    rng = np.random.default_rng(4)
    commands = [tuple(rng.uniform(-0.5, 0.5, 3)) for _ in range(4)]
    start = np.array([0.2, 0.1, 0.4])
    end = predict_base(start, commands, DT)
    a, shift = 0.9, np.array([1.5, -0.7])
    R = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    moved = predict_base([*(R @ start[:2] + shift), start[2] + a], commands, DT)
    assert moved[:2] == pytest.approx(R @ end[:2] + shift)
    assert moved[2] == pytest.approx(end[2] + a)


@pytest.mark.slow
def test_a_known_latency_keeps_the_base_on_its_plan_under_a_delay():
    """husky-pull with every command two periods late: the tracker, fed the measured pose, lost
    the base (2.9 m off the plan, 2026-12-22); told the latency it stays within centimetres.
    The late grasp's wait (SimSettings.grasp_wait, 2026-12-24) holds the base while the late
    hand reaches the bar, which alone keeps it within 3 cm: the executor before it
    (grasp_wait = 0) shows what the latency does. Open loop: since the re-solve's cap of 9
    iterations (2026-12-25) the replanner alone brings this run back onto the plan (2.6 cm)."""
    from doorway.cli import example_scenes
    from doorway.faults import Faults
    from doorway.planning.planner import plan
    from doorway.scene import load_scene
    from doorway.simulation import SimSettings, simulate

    scene = load_scene(example_scenes()[0].parent / "husky" / "husky-pull.toml")
    p = plan(scene)
    late = SimSettings(faults=Faults(delay=2), grasp_wait=0.0, replan=False)
    unknown = simulate(scene, p, late).metrics
    known = simulate(scene, p, replace(late, latency=2))
    assert unknown["max_base_error_m"] > 0.5
    assert known.metrics["max_base_error_m"] < 0.05
    assert known.metrics["latency_periods"] == 2
    waited = simulate(scene, p, SimSettings(faults=Faults(delay=2))).metrics
    assert waited["success"] and waited["max_base_error_m"] < 0.05 and waited["paused_s"] > 0


@pytest.mark.slow
def test_a_pull_released_while_the_door_turns_no_longer_hits_the_hand():
    """scene-0006 of bench --simulate (a pull), commands two periods late and the latency
    known: the hand let go as the plan said while the door still turned at 0.27 rad/s, and the
    door coasted into the opening gripper 0.16 s later. Holding on until the door has stopped
    (Supervisor._let_go) lets go at a still door, and nothing is touched."""
    from doorway.benchmark import FamilySettings, generate_scenes
    from doorway.faults import Faults
    from doorway.planning.planner import plan
    from doorway.simulation import SimSettings, simulate

    scene = generate_scenes(7, 0, FamilySettings(arm_reach=True))[6]
    assert scene.name == "scene-0006" and scene.door_type == "pull"
    p = plan(scene)
    assert p.status == "solved", p.message
    delayed = SimSettings(faults=Faults(delay=2), latency=2)
    m = simulate(scene, p, delayed).metrics
    assert m["collisions"] == 0, m["collision_events"]
    assert m["success"] is True, m
    # let go as the plan says (release_brake_max 0, before 2026-12-22): the gripper on the panel
    old = simulate(scene, p, replace(delayed, release_brake_max=0.0)).metrics
    assert old["collision_events"][0]["robot"].startswith("gripper"), old["collision_events"]
    assert old["success"] is False


# --- the latency estimated online (doorway.latency) -----------------------------------------


def _commands(n, seed=0):
    """A base's drive commands (forward, lateral [m/s], yaw [rad/s]) that vary as a tracker's
    do: a smooth speed profile with turns and some period-to-period jitter."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT
    forward = 0.4 * np.sin(0.7 * t) + 0.05 * rng.standard_normal(n)
    yaw = 0.5 * np.sin(1.3 * t + 0.4) + 0.05 * rng.standard_normal(n)
    return np.column_stack([forward, np.zeros(n), yaw])


def _estimate(commands, delay, noise=0.0, prior=0, settings=None, seed=1):
    """Feed a LatencyEstimator the motion of a base whose commands arrive ``delay`` periods
    late: the velocity measured over period j is the command sent in period j - 1 - delay."""
    from doorway.latency import LatencyEstimator

    rng = np.random.default_rng(seed)
    est = LatencyEstimator(settings, prior=prior)
    for j, command in enumerate(commands):
        k = j - 1 - delay
        moved = commands[k] if k >= 0 else np.zeros(3)
        est.update(moved + noise * rng.standard_normal(3), command)
    return est


@pytest.mark.parametrize("delay", [0, 1, 2, 4, 9])
def test_the_estimator_finds_the_delay_of_the_commands_in_the_motion(delay):
    est = _estimate(_commands(200), delay, noise=0.02)
    assert est.latency == delay
    # it moves once, to the delay, when the first window is full, and stays there on noise
    assert [n for _, n in est.changes] == ([] if delay == 0 else [delay])
    assert all(k >= est.settings.window - 1 for k, _ in est.changes)  # 0-based periods


def test_the_estimator_leaves_a_wrong_prior_for_the_delay_the_motion_shows():
    est = _estimate(_commands(200), 1, noise=0.02, prior=5)
    assert est.latency == 1 and est.changes[-1][1] == 1


def test_a_start_from_rest_shows_the_delay_and_cruising_leaves_the_estimate_alone():
    """The step from standing to one speed shows when the commands arrive; after it the base
    cruises, which any delay explains as well as another: the estimate moves once, on the
    step, and not again on noise (switch_ratio, min_excitation)."""
    steady = np.tile([0.3, 0.0, 0.1], (300, 1))
    est = _estimate(steady, 3, noise=0.02, prior=1)
    assert est.latency == 3 and [n for _, n in est.changes] == [3]


def test_a_latency_that_changes_is_followed_within_a_window():
    """One period of delay for 6 s, then four (a loaded computer): the estimate follows within
    the 50-period window, and its errors are least at the delay the motion shows."""
    from doorway.latency import LatencyEstimator

    commands = _commands(300, seed=5)
    est = LatencyEstimator()
    found = {}
    for j, command in enumerate(commands):
        delay = 1 if j < 150 else 4
        k = j - 1 - delay
        est.update(commands[k] if k >= 0 else np.zeros(3), command)
        found[j] = est.latency
    assert found[149] == 1 and found[299] == 4
    switched = min(j for j in range(150, 300) if found[j] == 4)
    assert switched < 150 + est.settings.window
    assert int(np.argmin(est.errors())) == 4


def test_bad_estimator_settings_are_named():
    from doorway.exceptions import DoorwayError
    from doorway.latency import LatencyEstimator, LatencySettings

    with pytest.raises(DoorwayError, match=r"LatencySettings.window = 1: give a value >= 2"):
        LatencyEstimator(LatencySettings(window=1))
    with pytest.raises(DoorwayError, match=r"switch_ratio = 1.5: give a value in \(0, 1\]"):
        LatencyEstimator(LatencySettings(switch_ratio=1.5))
    with pytest.raises(DoorwayError, match=r"max_periods = -1: .* \(default 10\)"):
        LatencyEstimator(LatencySettings(max_periods=-1))


def test_the_body_velocity_of_an_arc_is_its_speed_and_turn_rate():
    """A base that drives an arc at (v, w) for one period: the displacement turned into the
    period's mean heading is all forward, none sideways, whichever way the base faces."""
    from doorway.kinematics import body_velocity

    v, w = 0.4, 0.8
    for heading in (0.0, 1.0, -2.8):
        start = np.array([0.5, -0.2, heading])
        end = predict_base(start, [(v, 0.0, w)], DT)
        assert body_velocity(end - start, end[2], DT) == pytest.approx([v, 0.0, w], abs=1e-9)
    # a straight line and a turn on the spot
    assert body_velocity(np.array([0.0, 0.02, 0.0]), math.pi / 2, DT) == pytest.approx([0.5, 0, 0])
    assert body_velocity(np.array([0.0, 0.0, 0.04]), 0.2, DT) == pytest.approx([0, 0, 1.0])


def test_the_body_velocity_is_invariant_under_rigid_motions_of_the_plane():
    from doorway.kinematics import body_velocity

    moved, heading = np.array([0.012, -0.004, 0.02]), 0.3
    a = 1.1
    R = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    turned = np.array([*(R @ moved[:2]), moved[2]])
    assert body_velocity(turned, heading + a, DT) == pytest.approx(
        body_velocity(moved, heading, DT)
    )


@pytest.mark.slow
def test_an_estimated_latency_takes_the_base_through_a_delayed_pull():
    """husky-pull with every command two periods late: without the latency the tracker lost
    the base and the run failed (2026-12-24, before the late grasp's wait, which alone gets it
    through now: the runs here are without it, grasp_wait = 0); estimating the latency from
    the encoders finds 2 within 2 s and the run succeeds. With no delay the estimate stays 0.
    Open loop: since the re-solve's cap of 9 iterations (2026-12-25) the replanner alone gets
    this run through without the latency."""
    from doorway.cli import example_scenes
    from doorway.faults import Faults
    from doorway.latency import LatencySettings
    from doorway.planning.planner import plan
    from doorway.scene import load_scene
    from doorway.simulation import SimSettings, simulate

    scene = load_scene(example_scenes()[0].parent / "husky" / "husky-pull.toml")
    p = plan(scene)
    # without the late grasp's wait, which alone gets this run through (the test above)
    auto = SimSettings(
        faults=Faults(delay=2), latency_estimation=LatencySettings(), grasp_wait=0, replan=False
    )
    m = simulate(scene, p, auto).metrics
    assert m["success"] is True, m["collision_events"]
    assert m["latency_estimated"] is True and m["latency_periods"] == 2
    assert [n for _, n in m["latency_changes"]] == [2]
    unknown = simulate(scene, p, replace(auto, latency_estimation=None)).metrics
    assert unknown["success"] is False and unknown["latency_periods"] == 0
    nominal = simulate(scene, p, replace(auto, faults=Faults())).metrics
    assert nominal["success"] is True and nominal["latency_changes"] == []


def test_an_estimate_that_cannot_reach_the_known_prior_is_refused_naming_both():
    from doorway.cli import example_scenes
    from doorway.exceptions import DoorwayError
    from doorway.latency import LatencySettings
    from doorway.planning.planner import plan
    from doorway.scene import load_scene
    from doorway.simulation import SimSettings, simulate

    scene = load_scene(example_scenes()[0].parent / "husky" / "husky-pull.toml")
    p = plan(scene)
    bad = SimSettings(latency=12, latency_estimation=LatencySettings())
    with pytest.raises(
        DoorwayError, match=r"max_periods = 10: .* \[SimSettings.latency = 12, 50\]"
    ):
        simulate(scene, p, bad)


@pytest.mark.parametrize("delay", [0, 1, 3])
def test_the_executor_pairs_the_encoders_with_the_commands_it_delayed(delay):
    """The simulator's own loop, without the tracker, the supervisor or the IK: each period
    its encoders (``_fuse``) and its actuation queue (``_actuate``) feed the estimator, the base
    driven in MuJoCo by a varied command that reaches the wheels ``delay`` periods late. The
    estimate is the delay: the measurement of each period is paired with the command that
    moved the base in it, whatever the delay (the slow husky-pull test checks the same end to
    end, at a delay of 2 only)."""
    import mujoco

    from doorway.cli import example_scenes
    from doorway.faults import Faults
    from doorway.latency import LatencySettings
    from doorway.planning.planner import plan
    from doorway.scene import load_scene
    from doorway.simulation import SimSettings, _Run

    scene = load_scene(example_scenes()[0].parent / "push-left.toml")
    s = SimSettings(faults=Faults(delay=delay), latency_estimation=LatencySettings())
    run = _Run(scene, plan(scene), s)
    m, d = run.world.model, run.world.data
    rng = np.random.default_rng(delay)
    u = np.zeros(3 if run.plan.drive == "omni" else 2)
    for k in range(150):
        run._fuse(run.world.base_pose())
        if k % 5 == 0:  # a new command every 0.2 s: forward/back and turning, small
            u = rng.uniform(-0.15, 0.15, len(u))
        run.u = u
        run._actuate()
        for _ in range(run.substeps):
            mujoco.mj_step(m, d)
    assert run.estimator.latency == delay
    assert [n for _, n in run.estimator.changes] == ([delay] if delay else [])
