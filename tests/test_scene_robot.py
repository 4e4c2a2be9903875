"""The [robot] section with footprints and presets: every bad input is refused (exit 2 from the
CLI, SceneError naming the key), explicit keys override a preset, and the footprint, arm and
handle keys survive Scene.to_toml_dict -> parse_scene."""

from __future__ import annotations

import copy
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from doorway import cli
from doorway.exceptions import SceneError
from doorway.footprint import COVER_TOLERANCE
from doorway.robots import PRESETS
from doorway.scene import dumps_toml, parse_scene
from robot_scenes import H915, RECT


def h915() -> dict[str, Any]:
    return tomllib.loads(H915)


def footprint_scene() -> dict[str, Any]:
    """A footprint robot without a preset, at a 1.0 m push door."""
    data = h915()
    data["robot"] = {
        "drive": "unicycle",
        "footprint": copy.deepcopy(RECT),
        "arm_mount": [0.1, 0.0],
        "arm_radius": 0.05,
        "reach": [0.5, 1.1],
        "max_speed": 0.6,
        "max_turn_rate": 1.0,
        "max_door_rate": 0.6,
    }
    data["door"].update(hinge=[0.0, -0.5], width=1.0, handle_distance=0.9)
    return data


@pytest.fixture(autouse=True)
def _no_planning(monkeypatch: pytest.MonkeyPatch) -> None:
    """A refused scene never reaches the planner; a call into it fails the test."""

    def refuse(*args: Any, **kwargs: Any) -> None:
        raise AssertionError("the planner was called: the scene passed validation")

    monkeypatch.setattr("doorway.planning.planner.plan", refuse)


Mutation = Callable[[dict[str, Any]], None]


def robot(**keys: Any) -> Mutation:
    def mutate(d: dict[str, Any]) -> None:
        d["robot"].update(keys)

    return mutate


def drop(*keys: str) -> Mutation:
    def mutate(d: dict[str, Any]) -> None:
        for k in keys:
            d["robot"].pop(k, None)

    return mutate


def door(**keys: Any) -> Mutation:
    def mutate(d: dict[str, Any]) -> None:
        d["door"].update(keys)

    return mutate


WIDE = [[0.25, 0.33], [-0.25, 0.33], [-0.25, -0.33], [0.25, -0.33]]  # [m] 0.5 long, 0.66 wide
BOW_TIE = [[0.4, 0.25], [-0.4, -0.25], [-0.4, 0.25], [0.4, -0.25]]
DENTED = [[0.4, 0.25], [0.0, 0.05], [-0.4, 0.25], [-0.4, -0.25], [0.4, -0.25]]

# (id, base scene, mutation, fragments the one-line message must hold)
BAD: list[tuple[str, Callable[[], dict[str, Any]], Mutation, list[str]]] = [
    (
        "unknown-preset",
        h915,
        robot(preset="husky-ur5"),
        ["[robot] preset", "husky-ur5", "not a known robot preset", "did you mean 'husky-ur10'"],
    ),
    (
        "preset-not-a-string",
        h915,
        robot(preset=10),
        ["[robot] preset", "not a known robot preset"],
    ),
    (
        "radius-and-footprint",
        footprint_scene,
        robot(radius=0.3),
        ["[robot] footprint", "radius", "both given"],
    ),
    (
        "preset-with-radius-and-footprint",
        h915,
        robot(radius=0.3, footprint=copy.deepcopy(RECT)),
        ["[robot] footprint", "both given"],
    ),
    (
        "neither-radius-nor-footprint",
        footprint_scene,
        drop("footprint"),
        ["[robot] radius", "missing", "footprint"],
    ),
    ("non-convex", footprint_scene, robot(footprint=DENTED), ["[robot] footprint", "not convex"]),
    ("bow-tie", footprint_scene, robot(footprint=BOW_TIE), ["[robot] footprint", "itself"]),
    (
        "clockwise",
        footprint_scene,
        robot(footprint=RECT[::-1]),
        ["[robot] footprint", "clockwise"],
    ),
    (
        "two-vertices",
        footprint_scene,
        robot(footprint=RECT[:2]),
        ["[robot] footprint", "at least 3"],
    ),
    (
        "vertex-not-a-pair",
        footprint_scene,
        robot(footprint=[[0.4, 0.25, 0.0], [-0.4, 0.25], [-0.4, -0.25]]),
        ["[robot] footprint", "[x, y] vertices"],
    ),
    (
        "arm-mount-outside",
        footprint_scene,
        robot(arm_mount=[0.45, 0.0]),
        ["[robot] arm_mount", "0.45", "outside the base footprint"],
    ),
    (
        "preset-arm-mount-outside",
        h915,
        robot(arm_mount=[0.0, 0.4]),
        ["[robot] arm_mount", "outside the base footprint"],
    ),
    (
        "door-narrower-than-footprint",
        footprint_scene,
        door(width=0.55, handle_distance=0.5),
        ["[door] width", "0.55", "footprint's y extent", "+ 2*safety_margin", "0.6"],
    ),
    (
        # the Husky is 0.67 m wide; a 0.74 m door leaves less than 2 * 0.04 m margin
        "door-narrower-than-husky",
        h915,
        door(width=0.74, handle_distance=0.7, hinge=[0.0, -0.37]),
        ["[door] width", "0.74", "footprint's y extent"],
    ),
    (
        # 0.5 m long, 0.66 m wide: a unicycle crosses with its 0.66 m across the doorway
        "door-narrower-than-a-wide-unicycle",
        footprint_scene,
        lambda d: (
            d["robot"].update(footprint=copy.deepcopy(WIDE)),
            d["door"].update(width=0.7, handle_distance=0.6, hinge=[0.0, -0.35]),
        ),
        ["[door] width", "0.7", "y extent", "unicycle", "0.76"],
    ),
    (
        "handle-too-high",
        h915,
        door(handle_height=1.25),
        ["[door] handle_height", "1.25", "<= 1.22"],
    ),
    (
        "handle-too-low",
        footprint_scene,
        door(handle_height=0.8),
        ["[door] handle_height", "0.8", ">= 0.865"],
    ),
    (
        "arm-radius-negative",
        footprint_scene,
        robot(arm_radius=-0.01),
        ["[robot] arm_radius", ">= 0"],
    ),
    (
        "door-too-thick",
        h915,
        door(thickness=0.2),
        ["[door] thickness", "0.2", "<= 0.1"],
    ),
    (
        "wall-too-thick",
        h915,
        lambda d: d.setdefault("wall", {}).update(thickness=0.8),
        ["[wall] thickness", "0.8", "<= 0.5"],
    ),
]


def _message(data: dict[str, Any]) -> str:
    with pytest.raises(SceneError) as info:
        parse_scene(data, source="bad.toml")
    return str(info.value)


def _assert_names(message: str, fragments: list[str]) -> None:
    for fragment in fragments:
        assert fragment.lower() in message.lower(), f"{fragment!r} not in {message!r}"


@pytest.mark.parametrize(
    ("base", "mutate", "fragments"), [b[1:] for b in BAD], ids=[b[0] for b in BAD]
)
def test_parse_scene_refuses_a_bad_robot(base, mutate, fragments):
    data = base()
    parse_scene(copy.deepcopy(data))  # the unmutated scene is fine
    mutate(data)
    _assert_names(_message(data), fragments)


@pytest.mark.parametrize(
    ("base", "mutate", "fragments"),
    [b[1:] for b in BAD[::3]],
    ids=[b[0] for b in BAD[::3]],
)
def test_cli_plan_exits_2_on_a_bad_robot(base, mutate, fragments, tmp_path: Path, capsys):
    data = base()
    mutate(data)
    path = tmp_path / "bad.toml"
    path.write_text(dumps_toml(data), encoding="utf-8")
    code = cli.main(["plan", str(path)])
    out, err = capsys.readouterr()
    assert code == 2
    assert out == ""
    assert err.startswith("doorway plan: error: ") and str(path) in err
    _assert_names(err, fragments)
    assert len(err.strip().splitlines()) == 1


# ---- a preset and what overrides it --------------------------------------------------------


def test_the_preset_fills_every_robot_key():
    scene = parse_scene(h915())
    r = scene.robot
    preset = PRESETS["husky-ur10"]
    assert r.preset == "husky-ur10"
    assert r.footprint == tuple(tuple(v) for v in preset.footprint)
    assert r.radius is None
    assert r.reach == preset.reach(0.95)
    assert r.arm_mount == tuple(preset.arm_mount) and r.arm_radius == preset.arm_radius
    assert (r.max_speed, r.safety_margin) == (preset.max_speed, preset.safety_margin)


def test_explicit_keys_override_the_preset():
    data = h915()
    data["robot"].update(max_speed=0.3, reach=[0.6, 1.0], safety_margin=0.02, arm_radius=0.0)
    r = parse_scene(data).robot
    assert (r.max_speed, r.reach, r.safety_margin, r.arm_radius) == (0.3, (0.6, 1.0), 0.02, 0.0)
    assert r.max_turn_rate == PRESETS["husky-ur10"].max_turn_rate  # the rest from the preset


def test_a_radius_replaces_the_preset_footprint():
    data = h915()
    data["robot"]["radius"] = 0.35
    r = parse_scene(data).robot
    assert r.footprint is None and r.radius == 0.35
    assert r.shape.is_disc and r.shape.width == pytest.approx(0.7)
    assert r.reach == PRESETS["husky-ur10"].reach(0.95)  # everything else stays the preset's


def test_a_footprint_replaces_the_preset_footprint():
    data = h915()
    data["robot"]["footprint"] = copy.deepcopy(RECT)
    r = parse_scene(data).robot
    assert r.footprint == tuple(tuple(v) for v in RECT)


def test_the_preset_reach_follows_the_handle_height():
    low, high = h915(), h915()
    high["door"]["handle_height"] = 1.22
    r_low, r_high = parse_scene(low).robot.reach, parse_scene(high).robot.reach
    assert r_high[1] < r_low[1]


def test_an_omni_base_passes_a_door_with_its_narrowest_extent():
    """The door the wide unicycle above cannot pass takes the same outline on an omni base (it
    crosses sideways); a unicycle's covering discs lie along x and stay tight across it."""
    data = footprint_scene()
    data["robot"].update(footprint=copy.deepcopy(WIDE), drive="omni")
    data["door"].update(width=0.7, handle_distance=0.6, hinge=[0.0, -0.35])
    omni = parse_scene(data).robot
    assert omni.passing_width == pytest.approx(0.5)
    wide = parse_scene(footprint_scene() | {"robot": {**data["robot"], "drive": "unicycle"}})
    unicycle = wide.robot
    assert unicycle.passing_width == pytest.approx(0.66)
    centres = np.array(unicycle.cover.centers)
    assert np.all(np.abs(centres[:, 1]) < 1e-12)  # along x
    assert unicycle.cover.radius <= 0.33 + COVER_TOLERANCE
    assert np.max(np.abs(np.array(omni.cover.centers)[:, 0])) < 1e-12  # along the long (y) axis


def test_door_exactly_as_wide_as_the_footprint_plus_margins_is_accepted():
    data = footprint_scene()
    data["robot"]["safety_margin"] = 0.05
    data["door"].update(width=0.6, handle_distance=0.55, hinge=[0.0, -0.3])
    data["start"]["pose"], data["goal"]["pose"] = [-1.5, 0.0, 0.0], [1.5, 0.0, 0.0]
    scene = parse_scene(data)
    assert scene.robot.shape.width + 2 * 0.05 == pytest.approx(0.6)


# ---- round trip ------------------------------------------------------------------------------


@pytest.mark.parametrize("make", [h915, footprint_scene], ids=["preset", "footprint"])
def test_to_toml_dict_round_trips_the_robot_and_handle_keys(make, tmp_path: Path):
    data = make()
    data["door"].update(handle_offset=0.07, thickness=0.035)
    data["wall"] = {"thickness": 0.12}
    if "footprint" in data["robot"]:  # (a preset computes its reach at each new height)
        data["door"]["handle_height"] = 1.1
    scene = parse_scene(data)
    text = dumps_toml(scene.to_toml_dict())
    again = parse_scene(tomllib.loads(text))
    assert again.robot.to_dict() == scene.robot.to_dict()
    for key in ("footprint", "arm_mount", "arm_radius", "reach"):
        assert getattr(again.robot, key) == getattr(scene.robot, key), key
    assert again.door.handle_offset == 0.07
    assert again.door.thickness == 0.035 and again.wall_thickness == 0.12
    assert again.door.handle_height == data["door"]["handle_height"]
    assert again.door == scene.door
    assert again == parse_scene(tomllib.loads(dumps_toml(again.to_toml_dict())))
