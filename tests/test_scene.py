"""Scene files: the examples load, bad scenes are refused with exit code 2 and a message naming
the key and the value, write_scene/load_scene round-trips, and Scene.transformed is rigid."""

from __future__ import annotations

import copy
import dataclasses
import math
import os
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from doorway import cli
from doorway.exceptions import SceneError
from doorway.scene import Scene, dumps_toml, load_scene, parse_scene, write_scene

EXAMPLES_DIR = Path(__file__).resolve().parents[1] / "examples"
EXAMPLES = sorted(EXAMPLES_DIR.glob("*.toml"))
PUSH_LEFT = EXAMPLES_DIR / "push-left.toml"

EXPECTED_DOOR_TYPE = {
    "push-left": "push",
    "push-right": "push",
    "pull-left": "pull",
    "pull-right": "pull",
    "pull-omni": "pull",
}

TOL = 1e-12


def base_dict() -> dict[str, Any]:
    """A fresh copy of push-left.toml as a nested dict."""
    return tomllib.loads(PUSH_LEFT.read_text(encoding="utf-8"))


@pytest.fixture(autouse=True)
def _no_planning(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every test here must fail before solving; a call into the planner is a test failure."""

    def refuse(*args: Any, **kwargs: Any) -> None:
        raise AssertionError("the planner was called: the scene passed validation")

    monkeypatch.setattr("doorway.planning.planner.plan", refuse)


# ---- 1. the examples ---------------------------------------------------------------------------


def test_all_expected_examples_are_present() -> None:
    assert {p.stem for p in EXAMPLES} == set(EXPECTED_DOOR_TYPE)
    assert {p.name for p in cli.example_scenes()} == {p.name for p in EXAMPLES}


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_example_loads_with_expected_door_type(path: Path) -> None:
    scene = load_scene(path)
    assert isinstance(scene, Scene)
    assert scene.name == path.stem
    assert scene.door_type == EXPECTED_DOOR_TYPE[path.stem]
    # the start and the goal lie on opposite sides of the wall
    assert (
        scene.side_of_wall((scene.start.x, scene.start.y))
        * scene.side_of_wall((scene.goal.x, scene.goal.y))
        < 0
    )


def test_example_units_are_converted() -> None:
    scene = load_scene(PUSH_LEFT)
    assert scene.robot.drive == "unicycle"
    assert scene.robot.reach == (0.35, 0.90)
    assert scene.door.hinge == (0.0, -0.5)
    assert math.isclose(scene.door.closed_angle, math.pi / 2, abs_tol=TOL)
    assert math.isclose(scene.door.swing, -math.pi / 2, abs_tol=TOL)
    assert scene.bounds == ((-2.5, 2.5), (-1.5, 1.5))
    assert scene.planner.steps == 50
    assert math.isclose(scene.planner.dt, 0.4)
    omni = load_scene(EXAMPLES_DIR / "pull-omni.toml")
    assert omni.robot.drive == "omni"
    assert len(omni.obstacles) == 1
    assert omni.obstacles[0].center == (1.0, 0.8)
    # defaults apply when [wall] and [planner] are absent
    assert omni.wall_extent == 5.0
    assert omni.planner.formulation == "robust"


def test_parse_scene_matches_load_scene() -> None:
    assert parse_scene(base_dict()) == load_scene(PUSH_LEFT)


def test_door_type_flips_with_swing_and_with_start_side() -> None:
    data = base_dict()
    data["door"]["open_angle_deg"] = 90.0
    assert parse_scene(data).door_type == "pull"
    data = base_dict()
    data["start"]["pose"], data["goal"]["pose"] = [1.8, 0.0, 180.0], [-1.8, 0.0, 180.0]
    assert parse_scene(data).door_type == "pull"


# ---- 2. bad scenes -----------------------------------------------------------------------------

Mutation = Callable[[dict[str, Any]], None]


def _set(section: str, key: str, value: Any) -> Mutation:
    def mutate(d: dict[str, Any]) -> None:
        d[section][key] = value

    return mutate


def _delete(section: str, key: str | None = None) -> Mutation:
    def mutate(d: dict[str, Any]) -> None:
        if key is None:
            del d[section]
        else:
            del d[section][key]

    return mutate


def _top(key: str, value: Any) -> Mutation:
    def mutate(d: dict[str, Any]) -> None:
        d[key] = value

    return mutate


def _pose(section: str, pose: list[float]) -> Mutation:
    return _set(section, "pose", pose)


def _obstacles(*items: dict[str, Any]) -> Mutation:
    return _top("obstacles", [dict(i) for i in items])


# (id, mutation, fragments that must all appear in the message, case-insensitive)
BAD_SCENES: list[tuple[str, Mutation, list[str]]] = [
    ("missing-robot", _delete("robot"), ["[robot] section", "missing"]),
    (  # a 40-corner "circle": each corner is rows at every knot (200 took 80 s to compile)
        "footprint-too-many-corners",
        lambda d: (
            d["robot"].pop("radius"),
            d["robot"].__setitem__(
                "footprint",
                [
                    [0.3 * math.cos(2 * math.pi * i / 40), 0.3 * math.sin(2 * math.pi * i / 40)]
                    for i in range(40)
                ],
            ),
        ),
        ["[robot] footprint", "40 vertices", "at most 16"],
    ),
    ("speed-1e-300", _set("robot", "max_speed", 1e-300), ["[robot] max_speed", ">= 0.001"]),
    (  # 4000 digits: no float holds it; it was quoted as "inf must be finite"
        "radius-4000-digits",
        _set("robot", "radius", int("9" * 4000)),
        ["[robot] radius = 9999", "larger than any physical value"],
    ),
    ("wall-extent-1e-20", _set("wall", "extent", 1e-20), ["[wall] extent", ">= 0.05"]),
    (
        "section-typo",
        _top("robt", {"radius": 0.3}),
        ["[robt] is not a known section", "did you mean [robot]"],
    ),
    ("missing-door", _delete("door"), ["door", "missing"]),
    ("missing-start", _delete("start"), ["start", "missing"]),
    ("missing-door-width", _delete("door", "width"), ["[door] width", "missing"]),
    ("missing-robot-radius", _delete("robot", "radius"), ["[robot] radius", "missing"]),
    ("missing-goal-pose", _delete("goal", "pose"), ["[goal] pose", "missing"]),
    ("radius-string", _set("robot", "radius", "big"), ["[robot] radius", "big", "number"]),
    ("radius-negative", _set("robot", "radius", -0.3), ["[robot] radius", "-0.3"]),
    ("radius-zero", _set("robot", "radius", 0.0), ["[robot] radius", "= 0"]),
    ("radius-bool", _set("robot", "radius", True), ["[robot] radius", "true", "number"]),
    ("speed-bool", _set("robot", "max_speed", False), ["[robot] max_speed", "false"]),
    ("margin-negative", _set("robot", "safety_margin", -0.01), ["safety_margin", "-0.01"]),
    ("reach-reversed", _set("robot", "reach", [0.9, 0.4]), ["[robot] reach", "[0.9, 0.4]"]),
    ("reach-equal", _set("robot", "reach", [0.5, 0.5]), ["[robot] reach", "[0.5, 0.5]"]),
    ("reach-negative-min", _set("robot", "reach", [-0.1, 0.9]), ["[robot] reach", "-0.1"]),
    ("reach-short", _set("robot", "reach", [0.35]), ["[robot] reach", "[0.35]", "2"]),
    ("reach-long", _set("robot", "reach", [0.1, 0.2, 0.3]), ["[robot] reach", "[0.1, 0.2, 0.3]"]),
    ("reach-strings", _set("robot", "reach", ["a", "b"]), ["[robot] reach", "'a'"]),
    ("reach-scalar", _set("robot", "reach", 0.5), ["[robot] reach", "0.5"]),
    ("drive-tank", _set("robot", "drive", "tank"), ["[robot] drive", "tank", "unicycle"]),
    (
        "unknown-key-radious",
        _set("robot", "radious", 0.3),
        ["[robot] radious", "0.3", "did you mean 'radius'"],
    ),
    ("unknown-top-key", _top("robots", 1), ["robots", "did you mean 'robot'"]),
    ("unknown-door-key", _set("door", "colour", "red"), ["[door] colour", "red", "known keys"]),
    (
        "door-too-narrow",
        _set("door", "width", 0.6),
        ["[door] width", "0.6", "2*(radius + safety_margin)", "0.7"],
    ),
    ("door-width-negative", _set("door", "width", -1.0), ["[door] width", "-1"]),
    ("handle-beyond-width", _set("door", "handle_distance", 1.2), ["handle_distance", "1.2"]),
    ("handle-zero", _set("door", "handle_distance", 0), ["handle_distance", "= 0"]),
    ("open-angle-zero", _set("door", "open_angle_deg", 0), ["open_angle_deg = 0"]),
    # 1.0 m panel opened 40 deg: a 0.643 m gap to the far jamb, less than 2 * (0.30 + 0.05)
    (
        "open-angle-gap-too-narrow",
        _set("door", "open_angle_deg", -40.0),
        ["open_angle_deg = -40.0", "gap", "0.643"],
    ),
    ("open-angle-200", _set("door", "open_angle_deg", 200), ["open_angle_deg = 200"]),
    ("open-angle-minus-200", _set("door", "open_angle_deg", -200.5), ["open_angle_deg = -200.5"]),
    ("hinge-short", _set("door", "hinge", [0.0]), ["[door] hinge", "[0.0]"]),
    ("closed-angle-string", _set("door", "closed_angle_deg", "up"), ["closed_angle_deg", "up"]),
    ("wall-extent-zero", _set("wall", "extent", 0.0), ["[wall] extent", "= 0"]),
    ("robot-not-a-table", _top("robot", 3), ["robot", "3", "table"]),
    ("name-empty", _top("name", "  "), ["name", "non-empty"]),
    ("start-pose-short", _pose("start", [-1.8, 0.0]), ["[start] pose", "[-1.8, 0.0]", "3"]),
    (
        "start-in-wall",
        _pose("start", [0.05, -2.0, 0.0]),
        ["[start] pose", "0.05", "-2.0", "collision", "wall"],
    ),
    (
        "start-in-obstacle",
        _obstacles({"center": [-1.8, 0.3], "radius": 0.2}),
        ["[start] pose", "-1.8", "collision", "obstacles[0]"],
    ),
    (
        "start-in-closed-door",
        _pose("start", [-0.1, 0.0, 0.0]),
        ["[start] pose", "-0.1", "collision", "door panel"],
    ),
    (
        "goal-in-open-door",
        _pose("goal", [0.5, -0.4, 0.0]),
        ["[goal] pose", "0.5", "-0.4", "collision", "door panel"],
    ),
    ("goal-in-wall", _pose("goal", [0.1, 1.2, 0.0]), ["[goal] pose", "0.1", "1.2", "wall"]),
    (
        # the panel (1 m from the hinge at (0, -0.5)) sweeps over x > 0: a disc at (0.5, 0) is hit
        "obstacle-in-door-swing",
        _obstacles({"center": [0.5, 0.0], "radius": 0.1}),
        ["[obstacles[0]] center", "0.5", "swing"],
    ),
    (
        "reach-shorter-than-base",
        _set("robot", "reach", [0.1, 0.3]),
        ["[robot] reach", "[0.1, 0.3]", "radius + safety_margin"],
    ),
    ("steps-huge", _set("planner", "steps", 10**12), ["[planner] steps", "<= 5000"]),
    (
        # 0.32 m from the open panel: clear of the 0.30 m radius but inside the 0.05 m margin
        "goal-inside-safety-margin",
        _pose("goal", [0.5, -0.18, 0.0]),
        ["[goal] pose", "0.5", "-0.18", "door panel (open)", "safety_margin"],
    ),
    (
        "goal-in-obstacle",
        _obstacles({"center": [1.0, 1.2], "radius": 0.2}, {"center": [1.8, 0.1], "radius": 0.1}),
        ["[goal] pose", "1.8", "collision", "obstacles[1]"],
    ),
    ("start-outside-bounds", _pose("start", [-2.8, 0.0, 0.0]), ["[start] pose", "-2.8", "bounds"]),
    ("goal-outside-bounds", _pose("goal", [1.8, 1.6, 0.0]), ["[goal] pose", "1.6", "bounds"]),
    (
        # the centre is inside the box, the 0.30 m disc is not: [bounds] hold the whole base
        "start-outline-out-of-bounds",
        _pose("start", [-2.4, 0.0, 0.0]),
        ["[start] pose", "-2.4", "outside [bounds]", "outline stands 0.200 m out"],
    ),
    (
        "goal-discs-inside-bounds-margin",
        _pose("goal", [1.8, 1.17, 0.0]),
        ["[goal] pose", "1.17", "too close to the sides of [bounds]", "safety_margin"],
    ),
    ("goal-same-side", _pose("goal", [-1.0, 1.0, 0.0]), ["[goal] pose", "-1.0", "same side"]),
    ("start-on-wall-line", _pose("start", [0.0, 0.0, 0.0]), ["[start] pose", "wall line"]),
    ("goal-on-wall-line", _pose("goal", [0.0, 0.1, 0.0]), ["[goal] pose", "wall line"]),
    ("steps-3", _set("planner", "steps", 3), ["[planner] steps", "3", ">= 10"]),
    ("steps-float", _set("planner", "steps", 50.0), ["[planner] steps", "50.0", "integer"]),
    ("steps-bool", _set("planner", "steps", True), ["[planner] steps", "true", "integer"]),
    ("duration-negative", _set("planner", "duration", -1), ["[planner] duration", "-1"]),
    ("duration-string", _set("planner", "duration", "long"), ["[planner] duration", "long"]),
    ("max-iterations-zero", _set("planner", "max_iterations", 0), ["max_iterations = 0"]),
    ("formulation-bad", _set("planner", "formulation", "fast"), ["formulation", "fast"]),
    ("solver-bad", _set("planner", "solver", "snopt"), ["[planner] solver", "snopt"]),
    (
        "obstacle-negative-radius",
        _obstacles({"center": [1.0, 1.0], "radius": -0.2}),
        ["[obstacles[0]] radius", "-0.2"],
    ),
    (
        "obstacle-missing-center",
        _obstacles({"radius": 0.2}),
        ["[obstacles[0]] center", "missing"],
    ),
    (
        "obstacle-unknown-key",
        _obstacles({"centre": [1.0, 1.0], "radius": 0.2}),
        ["obstacles[0]", "centre", "did you mean 'center'"],
    ),
    ("obstacles-not-array", _top("obstacles", 5), ["obstacles", "5", "array"]),
    ("bounds-reversed", _set("bounds", "x", [2.5, -2.5]), ["[bounds] x", "[2.5, -2.5]"]),
    ("bounds-empty-y", _set("bounds", "y", [1.0, 1.0]), ["[bounds] y", "[1.0, 1.0]"]),
    ("bounds-missing-y", _delete("bounds", "y"), ["[bounds] y", "missing"]),
]


def _run_plan_cli(path: Path, capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = cli.main(["plan", str(path)])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _assert_names(message: str, fragments: list[str]) -> None:
    for fragment in fragments:
        assert fragment.lower() in message.lower(), f"{fragment!r} not in message {message!r}"


@pytest.mark.parametrize(
    ("mutate", "fragments"),
    [pytest.param(m, f, id=i) for i, m, f in BAD_SCENES],
)
def test_cli_plan_refuses_bad_scene(
    mutate: Mutation, fragments: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = base_dict()
    mutate(data)
    path = tmp_path / "bad.toml"
    path.write_text(dumps_toml(data), encoding="utf-8")
    assert tomllib.loads(path.read_text(encoding="utf-8")) == data  # the writer is faithful

    code, out, err = _run_plan_cli(path, capsys)

    assert code == 2
    assert out == ""  # refused before anything was planned
    assert err.startswith("doorway plan: error: ")
    assert str(path) in err
    _assert_names(err, fragments)
    assert len(err.strip().splitlines()) == 1  # one message, no traceback


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux's /proc")
def test_cli_refuses_an_output_it_cannot_create_before_solving(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """/proc passes the permission tests (for root too) but takes no new file: before, the
    plan was solved and then refused."""
    path = tmp_path / "ok.toml"
    path.write_text(dumps_toml(base_dict()), encoding="utf-8")
    assert cli.main(["plan", str(path), "-o", "/proc/doorway-test-plan.json"]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and "-o /proc/doorway-test-plan.json" in captured.err
    assert "cannot create a file in /proc" in captured.err or os.geteuid() != 0
    # simulate --mcap without -o: refused before planning too
    assert cli.main(["simulate", str(path), "--mcap", "--no-video"]) == 2
    assert "--mcap" in capsys.readouterr().err


@pytest.mark.parametrize(
    "text",
    ["robot = [\n\n garbage ]]]", "[robot\nradius = 0.3", "name = 'a'\nname = 'b'\n"],
    ids=["unclosed-array", "unclosed-header", "duplicate-key"],
)
def test_cli_plan_refuses_invalid_toml(
    text: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "broken.toml"
    path.write_text(text, encoding="utf-8")
    code, out, err = _run_plan_cli(path, capsys)
    assert code == 2
    assert out == ""
    _assert_names(err, [str(path), "invalid TOML", "line"])


def test_cli_plan_refuses_missing_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "no-such-scene.toml"
    code, out, err = _run_plan_cli(path, capsys)
    assert code == 2
    assert out == ""
    _assert_names(err, [str(path), "cannot read scene file"])


def test_cli_plan_refuses_a_directory(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = _run_plan_cli(tmp_path, capsys)
    assert code == 2
    _assert_names(err, [str(tmp_path), "cannot read scene file"])


def test_cli_plan_refuses_non_utf8(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "latin1.toml"
    path.write_bytes(b'name = "caf\xe9"\n')
    code, _, err = _run_plan_cli(path, capsys)
    assert code == 2
    _assert_names(err, [str(path), "UTF-8"])


@pytest.mark.parametrize(
    ("mutate", "match"),
    [
        (_set("robot", "radius", "big"), r"\[robot\] radius = 'big'"),
        (_set("robot", "reach", [0.9, 0.4]), r"\[robot\] reach = \[0\.9, 0\.4\]"),
        (_set("robot", "radious", 0.3), r"did you mean 'radius'"),
        (_set("door", "open_angle_deg", 0), r"open_angle_deg = 0"),
        (_set("planner", "steps", 3), r"\[planner\] steps = 3 must be >= 10"),
        (_pose("start", [0.05, -2.0, 0.0]), r"\[start\] pose = \[0\.05, -2\.0, 0\.0\].*wall"),
        (_delete("robot"), r"\[robot\] section is missing"),
    ],
    ids=["radius-string", "reach", "unknown-key", "open-angle", "steps", "start-wall", "no-robot"],
)
def test_parse_scene_raises_scene_error(mutate: Mutation, match: str) -> None:
    data = base_dict()
    mutate(data)
    with pytest.raises(SceneError, match=match) as info:
        parse_scene(data, source="my-scene")
    assert info.value.exit_code == 2
    assert str(info.value).startswith("my-scene: ")


@pytest.mark.parametrize("data", [[1, 2], "scene", None], ids=["list", "str", "none"])
def test_parse_scene_refuses_non_table(data: Any) -> None:
    with pytest.raises(SceneError, match="must be a table") as info:
        parse_scene(data)
    assert info.value.exit_code == 2


def test_parse_scene_does_not_mutate_its_input() -> None:
    data = base_dict()
    before = copy.deepcopy(data)
    parse_scene(data)
    assert data == before


def test_boundary_values_are_accepted() -> None:
    data = base_dict()
    data["door"]["width"] = 0.7  # exactly 2 * (radius + safety_margin)
    data["door"]["handle_distance"] = 0.7  # exactly the width
    data["door"]["open_angle_deg"] = -180.0
    data["planner"]["steps"] = 10
    data["robot"]["reach"] = [0, 0.9]  # integers are numbers too
    scene = parse_scene(data)
    assert scene.door.width == 0.7
    assert scene.door.handle_distance == 0.7
    assert scene.planner.steps == 10
    assert scene.robot.reach == (0.0, 0.9)


# ---- 3. TOML round trip -----------------------------------------------------------------------


def assert_close(a: Any, b: Any, where: str = "scene") -> None:
    """Field-by-field equality, floats within TOL."""
    if dataclasses.is_dataclass(a) and not isinstance(a, type):
        assert type(a) is type(b), where
        for f in dataclasses.fields(a):
            assert_close(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, tuple | list):
        assert isinstance(b, tuple | list) and len(a) == len(b), f"{where}: {a!r} != {b!r}"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_close(x, y, f"{where}[{i}]")
    elif isinstance(a, float) and not isinstance(b, bool):
        assert isinstance(b, int | float), f"{where}: {b!r} is not a number"
        assert math.isclose(a, b, rel_tol=TOL, abs_tol=TOL), f"{where}: {a!r} != {b!r}"
    else:
        assert type(a) is type(b) and a == b, f"{where}: {a!r} != {b!r}"


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_toml_round_trip(path: Path, tmp_path: Path) -> None:
    scene = load_scene(path)
    out = tmp_path / "copy.toml"
    write_scene(scene, out)
    again = load_scene(out)
    assert_close(again, scene)
    # a second round trip is a fixed point of the writer
    out2 = tmp_path / "copy2.toml"
    write_scene(again, out2)
    assert load_scene(out2) == again


def test_round_trip_keeps_non_default_settings(tmp_path: Path) -> None:
    data = base_dict()
    data["name"] = 'quote " backslash \\ tab \t newline \n unicode ü ∅ del \x7f'
    data["wall"]["extent"] = 3.25
    data["planner"].update(formulation="paper", max_iterations=77, steps=33, duration=12.5)
    data["robot"]["safety_margin"] = 0.0
    data["start"]["pose"] = [-1.8, 0.1, 1e-7]
    data["obstacles"] = [
        {"center": [1.0, 1.0], "radius": 0.2},
        {"center": [-1.0, -1.0], "radius": 1e-3},
    ]
    scene = parse_scene(data)
    out = tmp_path / "custom.toml"
    write_scene(scene, out)
    assert_close(load_scene(out), scene)


def test_a_one_handle_door_round_trips_and_a_bad_value_names_the_key(tmp_path: Path) -> None:
    data = base_dict()
    data["door"]["handles"] = "start_side"
    scene = parse_scene(data)
    assert scene.door.handles == "start_side" and not scene.door.has_handle("goal_side")
    out = tmp_path / "one-handle.toml"
    write_scene(scene, out)
    assert load_scene(out).door.handles == "start_side"
    assert parse_scene(base_dict()).door.handles == "both"  # the default
    data["door"]["handles"] = "goal_side"
    with pytest.raises(SceneError, match=r"\[door\] handles.*'both', 'start_side'"):
        parse_scene(data)


def test_round_trip_without_bounds(tmp_path: Path) -> None:
    data = base_dict()
    del data["bounds"]
    scene = parse_scene(data)
    assert scene.bounds is None
    out = tmp_path / "nobounds.toml"
    write_scene(scene, out)
    assert "bounds" not in tomllib.loads(out.read_text(encoding="utf-8"))
    assert_close(load_scene(out), scene)


def test_dumps_toml_refuses_unknown_types() -> None:
    with pytest.raises(TypeError):
        dumps_toml({"x": object()})


# ---- 4. Scene.transformed ---------------------------------------------------------------------

SCENES = {p.stem: load_scene(p) for p in EXAMPLES}


def _rigid(angle: float, shift: tuple[float, float], p: tuple[float, float]) -> tuple[float, float]:
    c, s = math.cos(angle), math.sin(angle)
    return (c * p[0] - s * p[1] + shift[0], s * p[0] + c * p[1] + shift[1])


def _close_point(a: tuple[float, float], b: tuple[float, float], tol: float = 1e-9) -> bool:
    return math.dist(a, b) <= tol


def test_identity_transform_only_drops_bounds() -> None:
    for scene in SCENES.values():
        assert scene.transformed(0.0, (0.0, 0.0)) == dataclasses.replace(scene, bounds=None)


@settings(max_examples=25, deadline=None)
@given(
    name=st.sampled_from(sorted(SCENES)),
    angle=st.floats(-2 * math.pi, 2 * math.pi, allow_nan=False),
    shift=st.tuples(st.floats(-50.0, 50.0), st.floats(-50.0, 50.0)),
)
def test_transformed_is_a_rigid_motion(name: str, angle: float, shift: tuple[float, float]) -> None:
    scene = SCENES[name]
    moved = scene.transformed(angle, shift)

    assert moved.door_type == scene.door_type
    assert moved.start_side == scene.start_side
    assert moved.robot == scene.robot
    assert moved.planner == scene.planner
    assert moved.name == scene.name
    assert moved.wall_extent == scene.wall_extent
    assert moved.bounds is None

    d0, d1 = scene.door, moved.door
    assert _close_point(d1.hinge, _rigid(angle, shift, d0.hinge))
    assert math.isclose(d1.closed_angle, d0.closed_angle + angle, abs_tol=1e-12)
    assert (d1.swing, d1.width, d1.handle_distance) == (d0.swing, d0.width, d0.handle_distance)
    for panel in (d0.closed_angle, d0.open_angle):
        assert _close_point(d1.handle(panel + angle), _rigid(angle, shift, d0.handle(panel)))
        assert _close_point(d1.free_edge(panel + angle), _rigid(angle, shift, d0.free_edge(panel)))

    for q0, q1 in ((scene.start, moved.start), (scene.goal, moved.goal)):
        assert _close_point((q1.x, q1.y), _rigid(angle, shift, (q0.x, q0.y)))
        assert math.isclose(q1.heading, q0.heading + angle, abs_tol=1e-12)
        # the signed distance to the wall is invariant
        assert math.isclose(
            moved.side_of_wall((q1.x, q1.y)), scene.side_of_wall((q0.x, q0.y)), abs_tol=1e-9
        )

    assert len(moved.obstacles) == len(scene.obstacles)
    for o0, o1 in zip(scene.obstacles, moved.obstacles, strict=True):
        assert o1.radius == o0.radius
        assert _close_point(o1.center, _rigid(angle, shift, o0.center))

    for seg0, seg1 in zip(scene.wall_segments, moved.wall_segments, strict=True):
        for p0, p1 in zip(seg0, seg1, strict=True):
            assert _close_point(p1, _rigid(angle, shift, p0))

    # distances between all the scene's points are preserved
    pts0 = [d0.hinge, (scene.start.x, scene.start.y), (scene.goal.x, scene.goal.y)]
    pts1 = [d1.hinge, (moved.start.x, moved.start.y), (moved.goal.x, moved.goal.y)]
    for i in range(3):
        for j in range(i + 1, 3):
            assert math.isclose(
                math.dist(pts0[i], pts0[j]), math.dist(pts1[i], pts1[j]), abs_tol=1e-9
            )

    # the moved scene is still a valid scene and survives the TOML schema
    reparsed = parse_scene(tomllib.loads(dumps_toml(moved.to_toml_dict())))
    assert reparsed.door_type == scene.door_type
    assert_close(reparsed, moved)
