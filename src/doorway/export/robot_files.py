"""Robot files: the robot as URDF (with geometry) and MJCF, and a scene as a MuJoCo file.

:func:`robot_urdf_with_geometry` starts from :func:`doorway.manipulator.robot_urdf` (the chain
Pinocchio reads), roots it at ``base_link`` as ROS tools expect (the planar base joints go: the
base pose is the ``map -> base_link`` transform) and adds ``<visual>`` and ``<collision>``
elements from the same description: the base box and wheels, each arm capsule as a cylinder with
a sphere at each end (URDF has no capsule), the gripper's boxes.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ..manipulator import BASE_FRAME, HUSKY_UR10, Manipulator, robot_actuators_mjcf, robot_mjcf
from ..manipulator import robot_urdf as _robot_urdf
from ..scene import Scene
from .frames import quaternion_xyzw

_PLANAR = ("world", "base_x_link", "base_y_link")
_COLOURS = {"base": "0.85 0.7 0.1 1", "wheel": "0.1 0.1 0.1 1", "arm": "0.6 0.65 0.7 1"}
_COLOURS["gripper"] = "0.25 0.25 0.3 1"


def _fmt(v) -> str:
    return " ".join(repr(round(float(x), 9)) for x in v)


def _rpy(R: np.ndarray) -> tuple[float, float, float]:
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    return (math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0]))


def _shape(link: ET.Element, xyz, rpy, geometry: ET.Element, colour: str) -> None:
    """A ``<visual>`` and a ``<collision>`` of ``geometry`` at (xyz, rpy) in ``link``."""
    for tag in ("visual", "collision"):
        el = ET.SubElement(link, tag)
        ET.SubElement(el, "origin", xyz=_fmt(xyz), rpy=_fmt(rpy))
        el.append(geometry)
        if tag == "visual":
            mat = ET.SubElement(el, "material", name=f"rgba_{colour.replace(' ', '_')}")
            ET.SubElement(mat, "color", rgba=colour)


def _geometry(kind: str, **attrs: str) -> ET.Element:
    g = ET.Element("geometry")
    ET.SubElement(g, kind, **attrs)
    return g


def _capsule(link: ET.Element, start, end, radius: float, colour: str) -> None:
    p0, p1 = np.asarray(start, float), np.asarray(end, float)
    axis = p1 - p0
    length = float(np.linalg.norm(axis))
    z = axis / length
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    R = np.column_stack([x, np.cross(z, x), z])
    cyl = _geometry("cylinder", radius=repr(radius), length=repr(round(length, 9)))
    _shape(link, (p0 + p1) / 2, _rpy(R), cyl, colour)
    for p in (p0, p1):
        _shape(link, p, (0, 0, 0), _geometry("sphere", radius=repr(radius)), colour)


def robot_urdf_with_geometry(m: Manipulator = HUSKY_UR10) -> str:
    """URDF rooted at ``base_link`` with visual and collision geometry (see the module)."""
    root = ET.fromstring(_robot_urdf(m))
    for el in list(root):
        planar_link = el.tag == "link" and el.get("name") in _PLANAR
        planar_joint = el.tag == "joint" and el.find("child").get("link") in (*_PLANAR, BASE_FRAME)
        if planar_link or planar_joint:
            root.remove(el)
    links = {el.get("name"): el for el in root.iter("link")}
    base = links[BASE_FRAME]
    bx = m.base_box()
    size = _fmt(2 * np.asarray(bx.half_size))
    _shape(base, bx.center, (0, 0, 0), _geometry("box", size=size), _COLOURS["base"])
    b = m.base
    for sx in (-1, 1):
        for sy in (-1, 1):
            pos = (sx * b.wheelbase / 2, sy * (b.width / 2 - b.wheel_width / 2), b.wheel_radius)
            wheel = _geometry("cylinder", radius=repr(b.wheel_radius), length=repr(b.wheel_width))
            _shape(base, pos, (math.pi / 2, 0, 0), wheel, _COLOURS["wheel"])
    for link in m.links():
        el = links[link.name]
        colour = _COLOURS["gripper" if link.name == "gripper" else "arm"]
        for c in link.capsules:
            _capsule(el, c.start, c.end, c.radius, colour)
        for bb in link.boxes:
            size = _fmt(2 * np.asarray(bb.half_size))
            _shape(el, bb.center, (0, 0, 0), _geometry("box", size=size), colour)
    ET.indent(root)
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


_MJCF_DEFAULTS = """  <default>
    <default class="env"><geom contype="1" conaffinity="2"/></default>
    <default class="robot"><geom contype="2" conaffinity="1"/></default>
    <default class="gripper"><geom contype="2" conaffinity="1"/></default>
    <default class="visual"><geom contype="0" conaffinity="0" group="2"/></default>
  </default>"""


def robot_mjcf_file(m: Manipulator = HUSKY_UR10) -> str:
    """A complete MuJoCo model of the robot alone on a floor, with its actuators."""
    body = robot_mjcf(m)
    return f"""<mujoco model="husky_ur10">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast"/>
{_MJCF_DEFAULTS}
  <worldbody>
    <light pos="0 0 4" dir="0 0 -1" directional="true"/>
    <geom name="floor" class="env" type="plane" size="5 5 0.1" rgba="0.7 0.72 0.74 1"/>
{body}
  </worldbody>
  <actuator>
{robot_actuators_mjcf(m)}
  </actuator>
</mujoco>
"""


def export_robot(directory: str | Path, manipulator: Manipulator = HUSKY_UR10) -> list[Path]:
    """Write ``husky_ur10.urdf`` (with geometry) and ``husky_ur10.xml`` (MJCF) to ``directory``."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    urdf = out / "husky_ur10.urdf"
    urdf.write_text(robot_urdf_with_geometry(manipulator), encoding="utf-8")
    mjcf = out / "husky_ur10.xml"
    mjcf.write_text(robot_mjcf_file(manipulator), encoding="utf-8")
    return [urdf, mjcf]


def scene_mjcf(scene: Scene, settings=None, manipulator: Manipulator | None = None) -> str:
    """The simulator's MuJoCo scene with the robot standing at the scene's start pose.

    :func:`doorway.world.world_mjcf` puts the robot at the origin (the simulation then sets the
    base joints); here the ``base_link`` body itself is placed at the start, so a viewer that
    loads the file shows the scene as the run begins (base joints 0 = the start pose).
    """
    from ..world import world_mjcf

    xml = world_mjcf(scene, settings, manipulator)
    s = scene.start
    q = quaternion_xyzw(
        np.array(
            [
                [math.cos(s.heading), -math.sin(s.heading), 0.0],
                [math.sin(s.heading), math.cos(s.heading), 0.0],
                [0.0, 0.0, 1.0],
            ]
        )
    )
    old = f'<body name="{BASE_FRAME}" pos="0 0 0">'
    new = (
        f'<body name="{BASE_FRAME}" pos="{_fmt((s.x, s.y, 0.0))}" '
        f'quat="{_fmt((q[3], q[0], q[1], q[2]))}">'
    )
    if old not in xml:  # the world's robot body changed: keep the file valid, robot at origin
        return xml
    return xml.replace(old, new, 1)


def export_world(
    directory: str | Path, scene: Scene, settings=None, manipulator: Manipulator | None = None
) -> list[Path]:
    """Write ``scene.xml`` (open it with ``python -m mujoco.viewer --mjcf=DIR/scene.xml``)."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "scene.xml"
    path.write_text(scene_mjcf(scene, settings, manipulator), encoding="utf-8")
    return [path]
