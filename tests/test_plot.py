"""plot_plan writes a valid, warning-free PNG for unicycle and omni plans."""

from __future__ import annotations

import math
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from doorway.plan import Plan
from doorway.planning.formulation import WRIST_OFFSET, WRIST_RADIUS
from doorway.plot import _resample, plot_plan
from doorway.scene import Scene, load_scene

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "push-left.toml"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _hermite(times: np.ndarray, points: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Catmull-Rom curve through ``points`` at ``times``, at rest at both ends."""
    tangents = np.zeros_like(points)
    tangents[1:-1] = (points[2:] - points[:-2]) / (times[2:] - times[:-2])[:, None]
    seg = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
    h = times[seg + 1] - times[seg]
    s = ((t - times[seg]) / h)[:, None]
    h = h[:, None]
    return (
        (2 * s**3 - 3 * s**2 + 1) * points[seg]
        + (s**3 - 2 * s**2 + s) * h * tangents[seg]
        + (-2 * s**3 + 3 * s**2) * points[seg + 1]
        + (s**3 - s**2) * h * tangents[seg + 1]
    )


def synthetic_plan(scene: Scene, *, door_moves: bool = True) -> Plan:
    """A hand-made push-left traversal: approach, push the door open while holding it, pass."""
    n = scene.planner.steps
    t = np.linspace(0.0, scene.planner.duration, n + 1)
    door = scene.door
    # door: still until 5 s, a smooth swing to fully open by 13 s
    s = np.clip((t - 5.0) / 8.0, 0.0, 1.0)
    fraction = s * s * (3.0 - 2.0 * s) if door_moves else np.zeros_like(t)
    theta_door = door.closed_angle + door.swing * fraction
    # base: keyframes chosen to keep the handle within reach while the door moves
    key_t = np.array([0.0, 1.5, 5.0, 9.0, 13.0, 20.0])
    key_p = np.array(
        [
            [scene.start.x, scene.start.y],
            [scene.start.x + 0.3, scene.start.y],
            [-0.6, 0.15],
            [-0.15, 0.05],
            [0.45, 0.05],
            [scene.goal.x, scene.goal.y],
        ]
    )
    p = _hermite(key_t, key_p, t)
    x, y = p[:, 0], p[:, 1]
    dt = np.diff(t)
    dx, dy = np.diff(x), np.diff(y)
    omega_door = np.diff(theta_door) / dt

    if scene.robot.drive == "unicycle":
        theta_base = np.arctan2(np.gradient(y), np.gradient(x))  # direction of travel
        theta_base[0], theta_base[-1] = scene.start.heading, scene.goal.heading
        theta_base = np.unwrap(theta_base)
        mid = 0.5 * (theta_base[:-1] + theta_base[1:])
        controls = {
            "v": (np.cos(mid) * dx + np.sin(mid) * dy) / dt,
            "omega_base": np.diff(theta_base) / dt,
            "omega_door": omega_door,
        }
    else:
        theta_base = 0.35 * np.sin(math.pi * t / t[-1])
        mid = 0.5 * (theta_base[:-1] + theta_base[1:])
        wx, wy = dx / dt, dy / dt
        controls = {
            "vx": np.cos(mid) * wx + np.sin(mid) * wy,
            "vy": -np.sin(mid) * wx + np.cos(mid) * wy,
            "omega_base": np.diff(theta_base) / dt,
            "omega_door": omega_door,
        }
    return Plan(
        scene=scene.name,
        status="solved",
        drive=scene.robot.drive,
        door_type=scene.door_type,
        t=t,
        x=x,
        y=y,
        theta_base=theta_base,
        theta_door=theta_door,
        controls=controls,
    )


@pytest.fixture(scope="module")
def scene() -> Scene:
    return load_scene(EXAMPLE)


def _check_png(path: Path) -> None:
    assert path.is_file()
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE
    assert len(data) > 20_000


@pytest.mark.parametrize("drive", ["unicycle", "omni"])
def test_plot_plan_writes_png_without_warnings(scene: Scene, drive: str, tmp_path: Path) -> None:
    scene = replace(scene, robot=replace(scene.robot, drive=drive))
    plan = synthetic_plan(scene)
    assert set(plan.controls) >= {"omega_base", "omega_door"}
    target = tmp_path / "sub" / f"plan-{drive}.png"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        written = plot_plan(scene, plan, target)
    assert written == target
    _check_png(target)


def test_plot_plan_static_door_straight_segments_and_title(scene: Scene, tmp_path: Path) -> None:
    plan = synthetic_plan(scene, door_moves=False)
    plan.status = "failed"
    target = tmp_path / "static.png"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        written = plot_plan(scene, plan, str(target), title="door never moves", substeps=1)
    assert written == target
    _check_png(target)


@pytest.mark.parametrize("drive", ["unicycle", "omni"])
def test_base_path_between_knots_follows_the_constant_control_arc(drive: str) -> None:
    # constant controls: the base centre moves on one circle (centre and radius known)
    n, dt, v, lateral, omega = 8, 0.5, 0.4, 0.15 if drive == "omni" else 0.0, 0.6
    t = np.arange(n + 1) * dt
    theta = omega * t
    # centre of the circle for body velocity (v, lateral) and turn rate omega, start at origin
    centre = np.array([-lateral, v]) / omega
    offset = -centre
    x = centre[0] + np.cos(theta) * offset[0] - np.sin(theta) * offset[1]
    y = centre[1] + np.sin(theta) * offset[0] + np.cos(theta) * offset[1]
    names = ("v",) if drive == "unicycle" else ("vx", "vy")
    speeds = (v,) if drive == "unicycle" else (v, lateral)
    controls = {k: np.full(n, s) for k, s in zip(names, speeds, strict=True)}
    controls |= {"omega_base": np.full(n, omega), "omega_door": np.zeros(n)}
    plan = Plan(
        scene="arc",
        status="solved",
        drive=drive,
        door_type="push",
        t=t,
        x=x,
        y=y,
        theta_base=theta,
        theta_door=np.zeros(n + 1),
        controls=controls,
    )
    fine = _resample(plan, 7)
    assert len(fine.t) == 7 * n + 1
    radius = np.hypot(fine.x - centre[0], fine.y - centre[1])
    np.testing.assert_allclose(radius, np.hypot(*centre), atol=1e-12)
    np.testing.assert_allclose(fine.theta_base, omega * fine.t, atol=1e-12)
    np.testing.assert_allclose(fine.x[::7], x, atol=1e-12)


def _footprint_robot(scene: Scene) -> Scene:
    """push-left with a 0.5 x 0.36 m footprint, the arm mount ahead of the centre, an arm model."""
    robot = replace(
        scene.robot,
        radius=None,
        footprint=((0.25, 0.18), (-0.25, 0.18), (-0.25, -0.18), (0.25, -0.18)),
        arm_mount=(0.1, 0.0),
        arm_radius=0.05,
    )
    return replace(scene, robot=robot)


@pytest.mark.parametrize("door_moves", [True, False], ids=["door-moves", "door-still"])
def test_drawn_footprints_are_the_polygon_at_the_plans_poses(scene: Scene, door_moves: bool):
    from doorway.plot import N_BASE_SNAPSHOTS, N_REACH_SNAPSHOTS, _figure

    scene = _footprint_robot(scene)
    plan = synthetic_plan(scene, door_moves=door_moves)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fig = _figure(scene, plan, title=None, substeps=10)
    ax = fig.axes[0]
    fine = _resample(plan, 10)
    shape = scene.robot.shape
    at_poses = [
        shape.world_vertices(x, y, th)
        for x, y, th in zip(fine.x, fine.y, fine.theta_base, strict=True)
    ]
    drawn = [p for p in ax.patches if p.get_gid() == "footprint"]
    assert len(drawn) == N_BASE_SNAPSHOTS
    used = []
    for patch in drawn:
        xy = patch.get_xy()
        xy = xy[:-1] if np.allclose(xy[0], xy[-1]) else xy  # closed: first vertex repeated
        errors = [np.max(np.abs(xy - v)) for v in at_poses]
        j = int(np.argmin(errors))
        assert errors[j] < 1e-9, "a drawn footprint is not the polygon at a pose of the plan"
        used.append(j)
    assert used[0] == 0 and used[-1] == len(fine.t) - 1  # the start and the final pose
    assert len(set(used)) == len(used)
    # the planar arm: a band of the link's width from the arm mount, only while the door moves
    arms = [p for p in ax.patches if p.get_gid() == "arm"]
    assert len(arms) == (N_REACH_SNAPSHOTS if door_moves else 0)
    for band in arms:
        corners = band.get_xy()[:4]
        assert np.linalg.norm(corners[0] - corners[3]) == pytest.approx(0.1)  # 2 * arm_radius
        mount = 0.5 * (corners[0] + corners[3])
        # the band starts at the arm mount of some knot of the plan
        c, s = np.cos(plan.theta_base), np.sin(plan.theta_base)
        mounts = np.column_stack([plan.x + 0.1 * c, plan.y + 0.1 * s])
        assert np.min(np.linalg.norm(mounts - mount, axis=1)) < 1e-9
    # and a wrist-1 disc beside each band's grip end, on the left of grip -> mount
    wrists = [p for p in ax.patches if p.get_gid() == "wrist"]
    assert len(wrists) == len(arms)
    for band, disc in zip(arms, wrists, strict=True):
        corners = band.get_xy()[:4]
        mount, grip = 0.5 * (corners[0] + corners[3]), 0.5 * (corners[1] + corners[2])
        u = (mount - grip) / np.linalg.norm(mount - grip)
        rel = np.asarray(disc.center) - grip
        assert rel @ u == pytest.approx(WRIST_OFFSET[0])
        assert rel @ np.array([-u[1], u[0]]) == pytest.approx(WRIST_OFFSET[1])
        assert disc.radius == pytest.approx(WRIST_RADIUS)


def test_disc_footprints_are_circles_of_the_radius(scene: Scene):
    from doorway.plot import _figure

    fig = _figure(scene, synthetic_plan(scene), title=None, substeps=10)
    drawn = [p for p in fig.axes[0].patches if p.get_gid() == "footprint"]
    assert drawn and all(p.get_radius() == scene.robot.radius for p in drawn)


def test_one_kinematics_for_everything_but_the_verifier(examples_dir):
    # the reference, the plot and the replays sample a plan with doorway.kinematics; the
    # verifier keeps its own copy, and the two agree
    import importlib

    from doorway import kinematics

    verifier = importlib.import_module("doorway.verify")
    from doorway.planning.planner import plan as make_plan
    from doorway.reference import Reference

    scene = load_scene(examples_dir / "pull-left.toml")
    p = make_plan(scene)
    ours = kinematics.sample(p, 7)
    theirs = verifier.interpolate(p, 7)
    for a, b in zip(ours, theirs, strict=True):
        np.testing.assert_allclose(a, b, atol=1e-12)
    ref = Reference(p)
    for i in range(0, len(ours[0]) - 1, 37):
        r = ref.at(float(ours[0][i]))
        assert (r.x, r.y, r.theta, r.door) == pytest.approx(
            (ours[1][i], ours[2][i], ours[3][i], ours[4][i]), abs=1e-9
        )
    moving = kinematics.door_moving(p)
    assert moving.any()
    a, b = kinematics.moving_runs(moving)[0]
    assert ref.door_motion_window() == (pytest.approx(p.t[a]), pytest.approx(p.t[b]))
    src = {
        m: (Path(kinematics.__file__).parent / m).read_text()
        for m in ("reference.py", "plot.py", "base_tracker.py")
    }
    assert all("from .verify import" not in text for text in src.values())


def test_the_contact_schedule_is_drawn_at_its_times(scene: Scene):
    """Each contact is two lines at t_start and t_end on the opening axes, with its mode, face
    and distance from the hinge in the label."""
    from doorway.contacts import Contact
    from doorway.plot import C_CONTACT, _figure

    early = Contact(4.0, 9.5, "grasp", "start_side", 0.83)
    late = Contact(14.0, 17.0, "push", "goal_side", 0.6)
    plan = replace(synthetic_plan(scene), contacts=(early, late))
    assert plan.t[-1] == pytest.approx(20.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fig = _figure(scene, plan, title=None, substeps=10)
    opening = next(ax for ax in fig.axes if ax.get_ylabel() == "opening [deg]")
    lines = [ln for ln in opening.get_lines() if ln.get_color() == C_CONTACT]
    assert sorted(float(ln.get_xdata()[0]) for ln in lines) == [4.0, 9.5, 14.0, 17.0]
    (first,) = [t for t in opening.texts if t.get_text().startswith("grasp")]
    assert first.get_text() == "grasp: start-side face,\n0.83 m from the hinge"
    assert (first.xy[0], first.get_ha()) == (9.5, "left")  # after the interval
    (second,) = [t for t in opening.texts if t.get_text().startswith("push")]
    assert second.get_text() == "push: goal-side face,\n0.60 m from the hinge"
    assert (second.xy[0], second.get_ha()) == (14.0, "right")  # late: before it
