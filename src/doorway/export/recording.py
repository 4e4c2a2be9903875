"""Recording: a plan or a simulated run as ROS 2 messages in an MCAP file (``doorway[ros]``).

The file has the ``ros2`` profile, CDR-encoded messages and the standard ROS 2 (Humble) message
definitions as its schemas, so ``ros2 bag play`` and Foxglove open it without plugins. The
definitions are the ones that ``rosbags`` ships for ROS 2 Humble; the messages are encoded by
``mcap-ros2-support`` and written by ``mcap``.

Topics (stamps start at :data:`START_TIME_NS`, the run's t = 0):

============================  ===============================  ====================================
topic                         type                             content
============================  ===============================  ====================================
``/tf_static``                ``tf2_msgs/msg/TFMessage``       map -> door_hinge, wrist_3_link ->
                                                               gripper -> grip (once, latched)
``/tf``                       ``tf2_msgs/msg/TFMessage``       map -> base_link -> arm links,
                                                               door_hinge -> door_panel
``/joint_states``             ``sensor_msgs/msg/JointState``   six arm joints and ``door_hinge``
``/plan/path``                ``nav_msgs/msg/Path``            the planned base path (once)
``/plan/trajectory``          ``trajectory_msgs/msg/           base_x, base_y, base_yaw and
                              JointTrajectory``                door_hinge at the plan's knots
``/robot_description``        ``std_msgs/msg/String``          the URDF with geometry (latched)
``/scene/markers``            ``visualization_msgs/msg/        walls, door, obstacles, start and
                              MarkerArray``                    goal, footprint; reach annulus
                                                               while grasping
``/contacts``                 ``std_msgs/msg/String``          JSON: the contact schedule, then
                                                               one message per contact change
``/metrics``                  ``std_msgs/msg/String``          JSON: the run's metrics (at the end)
============================  ===============================  ====================================
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from ..exceptions import DoorwayError
from ..manipulator import ARM_JOINTS, HUSKY_UR10, Manipulator
from ..scene import Scene
from . import frames as fr
from .markers import scene_markers, state_markers
from .replay import Replay
from .robot_files import robot_urdf_with_geometry

START_TIME_NS = 1_767_225_600 * 10**9  # 2026-01-01T00:00:00Z: t = 0 of every recording
TYPES = {
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/joint_states": "sensor_msgs/msg/JointState",
    "/plan/path": "nav_msgs/msg/Path",
    "/plan/trajectory": "trajectory_msgs/msg/JointTrajectory",
    "/robot_description": "std_msgs/msg/String",
    "/scene/markers": "visualization_msgs/msg/MarkerArray",
    "/contacts": "std_msgs/msg/String",
    "/metrics": "std_msgs/msg/String",
}
LATCHED = ("/tf_static", "/robot_description", "/plan/path", "/plan/trajectory")
# rosbag2's QoS record of a reliable, transient-local publisher (what robot_state_publisher
# offers on /tf_static and /robot_description): late subscribers such as RViz still get them
_LATCHED_QOS = (
    "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 1\n"
    "  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n"
    "  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n"
    "  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n"
    "  avoid_ros_namespace_conventions: false\n"
)


def stamp(t_s: float) -> dict[str, int]:
    """``builtin_interfaces/Time`` of run time ``t_s`` [s]."""
    ns = START_TIME_NS + round(t_s * 1e9)
    return {"sec": ns // 10**9, "nanosec": ns % 10**9}


def _header(t_s: float, frame: str) -> dict[str, Any]:
    return {"stamp": stamp(t_s), "frame_id": frame}


def _tf(t_s: float, tr: fr.Transform) -> dict[str, Any]:
    qx, qy, qz, qw = tr.quaternion
    x, y, z = (float(v) for v in tr.translation)
    return {
        "header": _header(t_s, tr.parent),
        "child_frame_id": tr.child,
        "transform": {
            "translation": {"x": x, "y": y, "z": z},
            "rotation": {"x": qx, "y": qy, "z": qz, "w": qw},
        },
    }


def _string(data: Any) -> dict[str, str]:
    return {"data": data if isinstance(data, str) else json.dumps(data, sort_keys=True)}


def _pose(x: float, y: float, heading: float, z: float = 0.0) -> dict[str, Any]:
    return {
        "position": {"x": x, "y": y, "z": z},
        "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(heading / 2), "w": math.cos(heading / 2)},
    }


def static_transforms(scene: Scene, robot: Manipulator = HUSKY_UR10) -> list[fr.Transform]:
    arm = fr.arm_transforms([0.0] * 6, robot)
    return [fr.hinge_transform(scene), *(t for t in arm if fr.is_static(t, robot))]


def dynamic_transforms(
    scene: Scene, replay: Replay, k: int, robot: Manipulator = HUSKY_UR10
) -> list[fr.Transform]:
    """The moving transforms at sample ``k``: base, arm joints, door panel."""
    x, y, th = (float(v) for v in replay.base[k])
    arm = fr.arm_transforms(replay.arm[k], robot)
    return [
        fr.base_transform(x, y, th),
        *(t for t in arm if not fr.is_static(t, robot)),
        fr.panel_transform(scene, float(replay.door[k])),
    ]


def _plan_messages(scene: Scene, replay: Replay) -> Iterator[tuple[float, str, dict]]:
    path = replay.plan_path
    yield (
        0.0,
        "/plan/path",
        {
            "header": _header(0.0, fr.MAP_FRAME),
            "poses": [
                {
                    "header": _header(float(t), fr.MAP_FRAME),
                    "pose": _pose(float(x), float(y), float(h)),
                }
                for t, x, y, h in path
            ],
        },
    )
    closed = scene.door.closed_angle
    yield (
        0.0,
        "/plan/trajectory",
        {
            "header": _header(0.0, fr.MAP_FRAME),
            "joint_names": ["base_x", "base_y", "base_yaw", fr.HINGE_JOINT],
            "points": [
                {
                    "positions": [float(x), float(y), float(h), float(d - closed)],
                    "time_from_start": {"sec": int(t // 1), "nanosec": round((t % 1) * 1e9)},
                }
                for (t, x, y, h), d in zip(path, replay.plan_door, strict=True)
            ],
        },
    )


def _contact_messages(replay: Replay) -> Iterator[tuple[float, str, dict]]:
    yield 0.0, "/contacts", _string({"schedule": replay.contacts})
    for group, items in replay.contacts.items():
        for c in items:
            for edge in ("start", "end"):
                t = float(c[f"{edge}_s"])
                yield t, "/contacts", _string({"event": edge, "group": group, **c})


def messages(
    scene: Scene, replay: Replay, robot: Manipulator = HUSKY_UR10
) -> list[tuple[float, str, dict]]:
    """Every (time [s], topic, message as a dict) of the recording, sorted by time."""
    out: list[tuple[float, str, dict]] = [
        (0.0, "/robot_description", _string(robot_urdf_with_geometry(robot))),
        (0.0, "/tf_static", {"transforms": [_tf(0.0, t) for t in static_transforms(scene, robot)]}),
        (0.0, "/scene/markers", {"markers": scene_markers(scene, robot)}),
    ]
    out += list(_plan_messages(scene, replay))
    out += list(_contact_messages(replay))
    names = [*ARM_JOINTS, fr.HINGE_JOINT]
    was_grasped = None
    closed = scene.door.closed_angle
    for k, t in enumerate(replay.t):
        t = float(t)
        moving = dynamic_transforms(scene, replay, k, robot)
        out.append((t, "/tf", {"transforms": [_tf(t, x) for x in moving]}))
        out.append(
            (
                t,
                "/joint_states",
                {
                    "header": _header(t, ""),
                    "name": names,
                    "position": [
                        *(float(q) for q in replay.arm[k]),
                        float(replay.door[k]) - closed,
                    ],
                },
            )
        )
        grasped = bool(replay.grasped[k])
        if grasped != was_grasped:
            out.append((t, "/scene/markers", {"markers": state_markers(scene, t, grasped, k == 0)}))
            was_grasped = grasped
    out.append((float(replay.t[-1]), "/metrics", _string(replay.metrics)))
    out.sort(key=lambda m: m[0])
    return out


def write_mcap(
    path: str | Path, scene: Scene, replay: Replay, robot: Manipulator | None = None
) -> Path:
    """Write the recording of ``replay`` to ``path`` (an ``.mcap`` file); the robot is the
    scene's own (:func:`doorway.world.scene_manipulator`) unless given."""
    if robot is None:
        from ..world import scene_manipulator

        robot = scene_manipulator(scene)
    try:
        from mcap.writer import Writer
        from mcap_ros2._dynamic import serialize_dynamic
        from rosbags.typesys import Stores, get_typestore
    except ImportError as exc:
        raise DoorwayError(
            f"writing MCAP needs the 'ros' extra ({exc.name} is missing); "
            "install it with: pip install 'doorway[ros]'"
        ) from exc
    store = get_typestore(Stores.ROS2_HUMBLE)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("wb") as stream:
        writer = Writer(stream)
        writer.start(profile="ros2", library="doorway")
        channels: dict[str, tuple[int, Any]] = {}
        schemas: dict[str, int] = {}
        encoders: dict[str, Any] = {}
        for topic, msgtype in TYPES.items():
            if msgtype not in schemas:
                text, _ = store.generate_msgdef(msgtype, ros_version=2)
                schemas[msgtype] = writer.register_schema(msgtype, "ros2msg", text.encode())
                encoders[msgtype] = serialize_dynamic(msgtype, text)[msgtype]
            # rosbag2 reads the publisher's QoS from this key; the others get its defaults
            meta = {"offered_qos_profiles": _LATCHED_QOS} if topic in LATCHED else {}
            cid = writer.register_channel(topic, "cdr", schemas[msgtype], metadata=meta)
            channels[topic] = (cid, encoders[msgtype])
        sequence: dict[str, int] = {}
        for t, topic, msg in messages(scene, replay, robot):
            cid, encode = channels[topic]
            ns = START_TIME_NS + round(t * 1e9)
            sequence[topic] = sequence.get(topic, 0) + 1
            writer.add_message(cid, ns, encode(msg), ns, sequence[topic])
        writer.add_metadata("doorway", {"scene": scene.name, "source": replay.source})
        writer.finish()
    return path
