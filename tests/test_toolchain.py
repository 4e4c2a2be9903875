"""Toolchain exports read back by independent readers: rosbags (MCAP), yourdfpy (URDF), MuJoCo
(MJCF), Pillow (GIF), and the HTML replay's embedded data."""

import json
import math
import xml.etree.ElementTree as ET
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mujoco")
pytest.importorskip("pinocchio")
rosbags = pytest.importorskip("rosbags")
pytest.importorskip("mcap_ros2")

from rosbags.rosbag2 import Reader  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from doorway import save_plan  # noqa: E402
from doorway.cli import main  # noqa: E402
from doorway.exceptions import DoorwayError  # noqa: E402
from doorway.export import frames as fr  # noqa: E402
from doorway.export.recording import START_TIME_NS, TYPES  # noqa: E402
from doorway.export.replay import load_replay, planned_contacts  # noqa: E402
from doorway.manipulator import ARM_JOINTS  # noqa: E402
from doorway.reference import Reference  # noqa: E402

HUSKY = Path(__file__).resolve().parents[1] / "examples" / "husky"
STORE = get_typestore(Stores.ROS2_HUMBLE)


def read_bag(path: Path) -> dict[str, list[tuple[float, object]]]:
    """Every message of an MCAP file by topic as (run time [s], message), decoded by rosbags."""
    out: dict[str, list] = {}
    with Reader(path) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types == TYPES
        for conn, stamp, raw in reader.messages():
            msg = STORE.deserialize_cdr(raw, conn.msgtype)
            out.setdefault(conn.topic, []).append(((stamp - START_TIME_NS) / 1e9, msg))
    return out


def tf_tree(bag) -> dict[str, str]:
    """child -> parent over /tf_static and /tf; each child must have one parent."""
    parent: dict[str, str] = {}
    for topic in ("/tf_static", "/tf"):
        for _, msg in bag[topic]:
            for t in msg.transforms:
                assert parent.setdefault(t.child_frame_id, t.header.frame_id) == t.header.frame_id
    return parent


def pose_at(bag, time_s: float, target: str) -> np.ndarray:
    """4x4 pose of ``target`` in map from the static transforms and the /tf message at time_s."""
    transforms = []
    dynamic = min(bag["/tf"], key=lambda m: abs(m[0] - time_s))[1]
    for msg in [bag["/tf_static"][0][1], dynamic]:
        for t in msg.transforms:
            q, p = t.transform.rotation, t.transform.translation
            R = _quat_matrix(q.x, q.y, q.z, q.w)
            transforms.append(
                fr.Transform(t.header.frame_id, t.child_frame_id, np.array([p.x, p.y, p.z]), R)
            )
    return fr.compose(transforms, target)


def _quat_matrix(x, y, z, w) -> np.ndarray:
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def urdf_links(text: str) -> set[str]:
    return {el.get("name") for el in ET.fromstring(text).iter("link")}


@pytest.fixture(scope="module")
def husky_plan(solved, tmp_path_factory):
    scene, plan = solved("husky/husky-push")
    assert plan.status == "solved"
    path = tmp_path_factory.mktemp("plan") / "plan.json"
    save_plan(plan, path)
    return scene, plan, path


@pytest.fixture(scope="module")
def sim_run(husky_plan, tmp_path_factory):
    """One CLI run: simulate --mcap --export-world, the run folder and the world folder."""
    _, _, plan_file = husky_plan
    root = tmp_path_factory.mktemp("sim")
    code = main(["simulate", str(HUSKY / "husky-push.toml"), "--plan", str(plan_file), "-o",
                 str(root / "run"), "--no-video", "--mcap", "--export-world", str(root / "world"),
                 "--quiet"])  # fmt: skip
    assert code == 0
    return root / "run", root / "world"


def test_plan_mcap_holds_the_plan_as_standard_ros2_messages(husky_plan, tmp_path, capsys):
    scene, plan, plan_file = husky_plan
    out = tmp_path / "plan.mcap"
    assert main(["export", str(plan_file), "--mcap", str(out), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["files"][0]["path"] == str(out) and out.read_bytes()[:5] == b"\x89MCAP"
    bag = read_bag(out)
    # the TF tree: every URDF link hangs from map, with the door's frames beside the robot
    parent = tf_tree(bag)
    urdf = bag["/robot_description"][0][1].data
    frames = urdf_links(urdf) | {fr.HINGE_FRAME, fr.PANEL_FRAME}
    assert set(parent) == frames
    for frame in frames:
        chain = [frame]
        while chain[-1] != fr.MAP_FRAME:
            chain.append(parent[chain[-1]])
            assert len(chain) < 20
    # base and door follow the plan (exact arcs between knots)
    ref = Reference(plan)
    for t in (0.0, 5.3, 12.0, plan.duration):
        p = ref.at(t)
        T = pose_at(bag, t, "base_link")
        assert T[:2, 3] == pytest.approx([p.x, p.y], abs=1e-6)
        assert math.atan2(T[1, 0], T[0, 0]) == pytest.approx(math.remainder(p.theta, math.tau))
        panel = pose_at(bag, t, fr.PANEL_FRAME)
        assert math.atan2(panel[1, 0], panel[0, 0]) == pytest.approx(
            math.remainder(p.door, math.tau)
        )
    # path and trajectory: the plan's knots
    path = bag["/plan/path"][0][1]
    xy = [(q.pose.position.x, q.pose.position.y) for q in path.poses]
    np.testing.assert_allclose(xy, np.column_stack([plan.x, plan.y]), atol=1e-9)
    traj = bag["/plan/trajectory"][0][1]
    assert traj.joint_names == ["base_x", "base_y", "base_yaw", fr.HINGE_JOINT]
    assert len(traj.points) == len(plan.t)
    last = traj.points[-1]
    assert last.time_from_start.sec + last.time_from_start.nanosec / 1e9 == pytest.approx(
        plan.duration
    )
    assert last.positions[3] == pytest.approx(plan.theta_door[-1] - scene.door.closed_angle)
    # joint states: the arm and the hinge, one per /tf message
    js = bag["/joint_states"]
    assert len(js) == len(bag["/tf"]) and list(js[0][1].name) == [*ARM_JOINTS, fr.HINGE_JOINT]
    # contacts: the schedule is the plan's door-moving interval
    schedule = json.loads(bag["/contacts"][0][1].data)["schedule"]["planned"]
    assert schedule == planned_contacts(plan) and len(schedule) == 1
    start, end = Reference(plan).door_motion_window()
    assert (schedule[0]["start_s"], schedule[0]["end_s"]) == pytest.approx((start, end), abs=1e-3)
    # markers: two walls, the door on its moving frame, the footprint on the base; the reach
    # annulus appears at the grasp and is deleted after it
    markers = [m for _, msg in bag["/scene/markers"] for m in msg.markers]
    by_ns = {}
    for m in markers:
        by_ns.setdefault(m.ns, []).append(m)
    assert len({m.id for m in by_ns["walls"]}) == 2
    assert by_ns["door"][0].header.frame_id == fr.PANEL_FRAME
    assert (
        by_ns["footprint"][0].header.frame_id == "base_link" and by_ns["footprint"][0].frame_locked
    )
    reach_times = [
        t for t, msg in bag["/scene/markers"] if any(m.ns == "reach" for m in msg.markers)
    ]
    assert reach_times[0] == pytest.approx(start, abs=0.06) and len(reach_times) == 2
    assert json.loads(bag["/metrics"][0][1].data)["status"] == "solved"


def test_simulated_run_mcap_tf_matches_the_simulators_poses(sim_run, husky_plan):
    import mujoco

    from doorway.world import World

    scene, _, _ = husky_plan
    run, _ = sim_run
    bag = read_bag(run / "run.mcap")
    replay = load_replay(run / "replay.json")
    world = World(scene)
    m, d = world.model, world.data
    # the simulator's model at the recorded states against the recording's TF tree
    for k in np.linspace(0, len(replay.t) - 1, 7).astype(int):
        t = float(replay.t[k])
        world.set_base_pose(*replay.base[k])
        world.set_arm_q(replay.arm[k])
        d.qpos[world.door_qpos] = replay.door[k] - scene.door.closed_angle
        mujoco.mj_kinematics(m, d)
        for body, frame in (("gripper", "gripper"), ("door", fr.PANEL_FRAME)):
            T = pose_at(bag, t, frame)
            b = m.body(body).id
            np.testing.assert_allclose(T[:3, 3], d.xpos[b], atol=1e-5)
            np.testing.assert_allclose(T[:3, :3], d.xmat[b].reshape(3, 3), atol=1e-5)
    # the contacts: planned grasp and the grasp the simulator closed and opened
    schedule = json.loads(bag["/contacts"][0][1].data)["schedule"]
    metrics = json.loads((run / "metrics.json").read_text())
    executed = schedule["executed"]
    assert executed and executed[0]["start_s"] == pytest.approx(metrics["grasp_time_s"], abs=0.05)
    assert schedule["forbidden"] == [] and metrics["collisions"] == 0
    assert json.loads(bag["/metrics"][-1][1].data)["success"] is True
    js = bag["/joint_states"][len(bag["/joint_states"]) // 2][1]
    ns = js.header.stamp.sec * 10**9 + js.header.stamp.nanosec - START_TIME_NS
    k = replay.index_at(ns / 1e9 + 1e-6)
    assert list(js.position[:6]) == pytest.approx(replay.arm[k], abs=1e-5)


def test_exported_urdf_forward_kinematics_match_pinocchio(tmp_path, capsys):
    yourdfpy = pytest.importorskip("yourdfpy")
    import pinocchio as pin

    from doorway.manipulator import pinocchio_models

    assert main(["robots", "--export", str(tmp_path), "--json"]) == 0
    written = {Path(f["path"]).name for f in json.loads(capsys.readouterr().out)["files"]}
    assert written == {"husky_ur10.urdf", "husky_ur10.xml"}
    urdf = yourdfpy.URDF.load(str(tmp_path / "husky_ur10.urdf"))
    assert urdf.validate()
    assert urdf.base_link == "base_link" and tuple(urdf.actuated_joint_names) == ARM_JOINTS
    for name in ("base_link", "upper_arm_link", "gripper"):
        assert urdf.link_map[name].visuals and urdf.link_map[name].collisions
    model, _ = pinocchio_models()
    data = model.createData()
    rng = np.random.default_rng(3)
    for _ in range(5):
        q_arm = rng.uniform(-math.pi, math.pi, 6)
        urdf.update_cfg(q_arm)
        q = np.concatenate([[0.0, 0.0, 0.0], q_arm])  # base at the origin
        pin.framesForwardKinematics(model, data, q)
        ours = fr.compose(fr.arm_transforms(q_arm), "grip", root="base_link")
        for frame in ("wrist_1_link", "gripper", "grip"):
            T_pin = data.oMf[model.getFrameId(frame)].homogeneous
            np.testing.assert_allclose(urdf.get_transform(frame, "base_link"), T_pin, atol=1e-9)
        np.testing.assert_allclose(ours, data.oMf[model.getFrameId("grip")].homogeneous, atol=1e-9)


def _step_without_warnings(path: Path, steps: int = 500):
    import mujoco

    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    for _ in range(steps):
        mujoco.mj_step(model, data)
    assert all(w.number == 0 for w in data.warning), [w.number for w in data.warning]
    assert np.all(np.isfinite(data.qpos))
    return model, data


def test_exported_mjcf_robot_and_world_load_and_step_in_mujoco(sim_run, tmp_path, husky_plan):
    from doorway.export.robot_files import export_robot

    scene, _, _ = husky_plan
    _step_without_warnings(export_robot(tmp_path)[1])
    _, world = sim_run
    _, data = _step_without_warnings(world / "scene.xml")
    base = data.body("base_link").xpos  # the exported scene starts with the robot at the start
    assert base[:2] == pytest.approx([scene.start.x, scene.start.y], abs=0.02)
    assert data.ncon == 0 or all(data.contact.dist >= -1e-3)


def test_animate_writes_a_gif_whose_frames_show_the_door_open(solved, tmp_path):
    from PIL import Image, ImageChops

    from doorway.export.animation import animate_plan

    scene, plan = solved("pull-left")
    path = animate_plan(scene, plan, tmp_path / "plan.gif", frames=6)
    with Image.open(path) as im:
        assert im.n_frames == 6
        im.seek(0)
        first = im.convert("RGB")
        im.seek(5)
        last = im.convert("RGB")
    assert ImageChops.difference(first, last).getbbox() is not None


def test_html_replay_is_self_contained_and_holds_every_frame(sim_run):
    from doorway.export.static_view import MAX_FRAMES

    run, _ = sim_run
    out = run / "view.html"
    assert main(["view", str(run), "--export", str(out), "--quiet"]) == 0
    text = out.read_text()
    assert "http://" not in text and "https://" not in text and "<script src" not in text
    data = json.loads(text.split('type="application/json">', 1)[1].split("</script>", 1)[0])
    n = len(data["t"])
    assert 10 < n <= MAX_FRAMES and data["source"] == "simulation"
    assert {"base_link", "gripper", fr.PANEL_FRAME} <= set(data["poses"])
    assert all(len(p) == n for p in data["poses"].values())
    start, end = data["poses"]["base_link"][0], data["poses"]["base_link"][-1]
    assert math.hypot(end[3] - start[3], end[7] - start[7]) > 3.0  # the base drove through


def test_view_of_a_scene_and_a_plan_writes_the_plan_replay(husky_plan, tmp_path):
    _, plan, plan_file = husky_plan
    out = tmp_path / "plan.html"
    assert main(["view", str(HUSKY / "husky-push.toml"), str(plan_file), "--export", str(out)]) == 0
    data = json.loads(out.read_text().split('type="application/json">', 1)[1].split("</script>")[0])
    assert data["source"] == "plan" and data["t"][-1] == pytest.approx(plan.duration)
    assert data["contacts"]["planned"] == planned_contacts(plan)


def test_bad_toolchain_input_exits_2_naming_the_option(husky_plan, tmp_path, capsys):
    plan_file = husky_plan[2]
    assert main(["export", str(plan_file), "--mcap", str(tmp_path / "a.mcap"), "--rate", "0"]) == 2
    assert "--rate" in capsys.readouterr().err
    data = json.loads(plan_file.read_text())
    data["scene"] = "no-such-scene"
    orphan = tmp_path / "orphan.json"
    orphan.write_text(json.dumps(data))
    assert main(["export", str(orphan), "--mcap", str(tmp_path / "b.mcap")]) == 2
    assert "--scene" in capsys.readouterr().err
    assert main(["view", str(tmp_path)]) == 2  # a folder without a run


def test_a_plan_of_another_scene_of_the_same_name_is_refused(husky_plan, tmp_path, capsys):
    """A plan of the Husky push renamed after the Husky's right-hinged push: found by that name
    among the built-in examples, it does not hold there; export and view refuse it (before,
    both wrote the other scene's door and exited 0)."""
    plan_file = husky_plan[2]
    data = json.loads(plan_file.read_text())
    data["scene"] = "husky-push-right"
    renamed = tmp_path / "renamed.json"
    renamed.write_text(json.dumps(data))
    assert main(["export", str(renamed), "--mcap", str(tmp_path / "c.mcap")]) == 2
    err = capsys.readouterr().err
    assert "does not hold in scene 'husky-push-right'" in err and "--scene" in err
    assert not (tmp_path / "c.mcap").exists()
    right = HUSKY / "husky-push-right.toml"
    assert main(["view", str(right), str(plan_file), "--export", str(tmp_path / "v.html")]) == 2
    assert "pass the scene the plan was made for" in capsys.readouterr().err
    # its own scene, named explicitly, is fine
    own = ["export", str(renamed), "--mcap", str(tmp_path / "d.mcap"), "--scene"]
    assert main([*own, str(HUSKY / "husky-push.toml"), "--quiet"]) == 0


def test_the_core_works_without_the_ros_extra(husky_plan, tmp_path, monkeypatch):
    from doorway.export.recording import write_mcap
    from doorway.export.replay import replay_from_plan

    scene, plan, _ = husky_plan
    for name in ("mcap", "mcap.writer", "mcap_ros2", "mcap_ros2._dynamic", "rosbags.typesys"):
        monkeypatch.setitem(__import__("sys").modules, name, None)
    with pytest.raises(DoorwayError, match=r"doorway\[ros\]"):
        write_mcap(tmp_path / "x.mcap", scene, replay_from_plan(plan))


def test_live_viewer_serves_the_viser_client_on_loopback(sim_run):
    pytest.importorskip("viser")
    import socket
    import threading
    import time
    import urllib.request

    from doorway.export.viewer import serve
    from doorway.toolchain_cli import load_view_source

    scene, replay = load_view_source(sim_run[0], None)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    thread = threading.Thread(target=serve, args=(scene, replay, port, 3.0))
    thread.start()
    body = b""
    try:
        for _ in range(40):
            try:
                body = urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2).read()
                break
            except OSError:
                time.sleep(0.25)
    finally:
        thread.join(timeout=30)
    assert b"<html" in body.lower() and b"viser" in body.lower()


def test_json_output_carries_the_error_of_bad_input(capsys):
    assert main(["robots", "husky-ur1O", "--json"]) == 2
    out = json.loads(capsys.readouterr().out)
    assert out["exit_code"] == 2 and "did you mean 'husky-ur10'" in out["error"]


def test_replay_grid_ignores_the_rounding_of_the_plans_last_time(husky_plan):
    """50 steps of 0.48 s end at 24.000000000000018 s: the 20 Hz replay is still 481 samples
    0.05 s apart (it was 482, every sample shifted off the plan's 0.05 s times)."""
    from doorway.export.replay import replay_from_plan

    _, plan, _ = husky_plan
    assert plan.t[-1] == pytest.approx(24.0)
    rounded = replace(plan, t=plan.t * ((24.0 + 1.8e-14) / plan.t[-1]))
    assert rounded.t[-1] > 24.0
    replay = replay_from_plan(rounded)
    assert len(replay.t) == 481
    np.testing.assert_allclose(np.diff(replay.t), 0.05, atol=1e-9)
