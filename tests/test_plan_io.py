"""Plan JSON files: save_plan/load_plan round-trips, malformed files are refused with
PlanFileError (exit code 2) naming the key, and `doorway verify` exits 2 on them."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from doorway import cli
from doorway.exceptions import PlanFileError, SceneError
from doorway.plan import CONTROL_NAMES, STATE_NAMES, Plan, load_plan, save_plan

EXAMPLES_DIR = Path(__file__).resolve().parents[1] / "examples"
PUSH_LEFT = EXAMPLES_DIR / "push-left.toml"
PULL_OMNI = EXAMPLES_DIR / "pull-omni.toml"


def make_plan(drive: str, n: int = 12, seed: int = 0, **overrides: Any) -> Plan:
    """A hand-made plan with random values (not a physically meaningful one)."""
    rng = np.random.default_rng(seed)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.05, 0.5, n))])
    fields: dict[str, Any] = {
        "scene": "hand-made",
        "status": "solved",
        "drive": drive,
        "door_type": "push",
        "t": t,
        "x": rng.normal(size=n + 1),
        "y": rng.normal(size=n + 1),
        "theta_base": rng.uniform(-10.0, 10.0, n + 1),
        "theta_door": rng.uniform(-np.pi, np.pi, n + 1),
        "controls": {k: rng.normal(size=n) for k in CONTROL_NAMES[drive]},
        "solve_time_s": float(rng.uniform(0.0, 5.0)),
        "formulation": "paper",
        "solver": {"name": "ipopt", "return_status": "Solve_Succeeded", "iterations": 42},
        "verification": {"ok": True, "checks": [{"name": "clearance", "ok": True}], "n": 3},
        "message": "hand-made plan ü",
    }
    fields.update(overrides)
    return Plan(**fields)


def valid_dict(drive: str = "unicycle", n: int = 5) -> dict[str, Any]:
    return make_plan(drive, n=n).to_json_dict()


def assert_same_plan(a: Plan, b: Plan) -> None:
    for key in ("t", *STATE_NAMES):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key), err_msg=key)
        assert getattr(b, key).dtype == np.float64
    assert a.controls.keys() == b.controls.keys()
    for key in a.controls:
        np.testing.assert_array_equal(a.controls[key], b.controls[key], err_msg=key)
    for key in (
        "scene",
        "status",
        "drive",
        "door_type",
        "formulation",
        "message",
        "solve_time_s",
        "solver",
        "verification",
    ):
        assert getattr(a, key) == getattr(b, key), key


# ---- 1. round trip -----------------------------------------------------------------------------


@pytest.mark.parametrize("drive", sorted(CONTROL_NAMES))
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_save_load_round_trip(drive: str, seed: int, tmp_path: Path) -> None:
    plan = make_plan(drive, n=7 + seed, seed=seed)
    path = tmp_path / "plan.json"
    save_plan(plan, path)
    loaded = load_plan(path)
    assert_same_plan(plan, loaded)
    assert set(loaded.controls) == set(CONTROL_NAMES[drive])
    assert loaded.n_steps == 7 + seed
    # saving the loaded plan reproduces the file byte for byte
    path2 = tmp_path / "plan2.json"
    save_plan(loaded, path2)
    assert path2.read_bytes() == path.read_bytes()


def test_round_trip_of_a_failed_minimal_plan(tmp_path: Path) -> None:
    plan = make_plan(
        "omni",
        n=1,
        status="failed",
        verification=None,
        solver={},
        message="IPOPT: Infeasible_Problem_Detected",
        solve_time_s=0.0,
    )
    path = tmp_path / "failed.json"
    save_plan(plan, path)
    loaded = load_plan(path)
    assert_same_plan(plan, loaded)
    assert loaded.verification is None
    assert loaded.n_steps == 1


def test_saved_file_is_strict_json_with_the_documented_keys(tmp_path: Path) -> None:
    plan = make_plan(
        "unicycle",
        solver={"name": "ipopt", "objective": np.float64(1.5), "dual_inf": float("nan")},
        verification={"ok": False, "worst": np.array([1.0, np.inf])},
    )
    path = tmp_path / "plan.json"
    save_plan(plan, path)

    def refuse(token: str) -> None:
        raise AssertionError(f"non-standard JSON token {token}")

    data = json.loads(path.read_text(encoding="utf-8"), parse_constant=refuse)
    assert {"scene", "status", "drive", "door_type", "t", "controls", *STATE_NAMES} <= set(data)
    assert data["solver"] == {"name": "ipopt", "objective": 1.5, "dual_inf": None}
    assert data["verification"] == {"ok": False, "worst": [1.0, None]}
    assert set(data["controls"]) == {"v", "omega_base", "omega_door"}


def test_plan_coerces_lists_to_float_arrays() -> None:
    plan = make_plan(
        "unicycle",
        n=2,
        x=[0, 1, 2],
        controls={"v": [1, 2], "omega_base": [0, 0], "omega_door": [0.5, 0.5]},
    )
    assert plan.x.dtype == np.float64
    assert plan.controls["v"].dtype == np.float64
    assert plan.n_steps == 2
    np.testing.assert_array_equal(plan.dt, np.diff(plan.t))


def test_extra_keys_are_ignored() -> None:
    data = valid_dict()
    data["comment"] = "written by hand"
    data["controls"]["vx"] = [0.0] * 5  # not a unicycle control
    plan = Plan.from_json_dict(data)
    assert set(plan.controls) == {"v", "omega_base", "omega_door"}


def test_integers_are_accepted_as_numbers() -> None:
    data = valid_dict(n=2)
    data["t"] = [0, 1, 2]
    plan = Plan.from_json_dict(data)
    np.testing.assert_array_equal(plan.t, [0.0, 1.0, 2.0])


# ---- 2. malformed plan files -------------------------------------------------------------------

Mutation = Callable[[dict[str, Any]], Any]


def _set(key: str, value: Any) -> Mutation:
    return lambda d: d.__setitem__(key, value)


def _del(key: str) -> Mutation:
    return lambda d: d.pop(key)


def _set_control(key: str, value: Any) -> Mutation:
    return lambda d: d["controls"].__setitem__(key, value)


def _del_control(key: str) -> Mutation:
    return lambda d: d["controls"].pop(key)


def _set_item(key: str, index: int, value: Any) -> Mutation:
    return lambda d: d[key].__setitem__(index, value)


# (id, drive of the valid plan, mutation, fragments the message must contain)
BAD_PLANS: list[tuple[str, str, Mutation, list[str]]] = [
    ("missing-x", "unicycle", _del("x"), ["'x'", "missing"]),
    ("missing-t", "unicycle", _del("t"), ["'t'", "missing"]),
    ("missing-theta-door", "omni", _del("theta_door"), ["'theta_door'", "missing"]),
    ("missing-controls", "unicycle", _del("controls"), ["'controls'", "missing"]),
    ("missing-status", "unicycle", _del("status"), ["'status'", "missing"]),
    ("missing-drive", "unicycle", _del("drive"), ["'drive'", "missing"]),
    ("x-too-short", "unicycle", lambda d: d["x"].pop(), ["'x'", "N+1"]),
    ("x-too-long", "unicycle", lambda d: d["x"].append(1.0), ["'x'", "N+1"]),
    ("y-empty", "omni", _set("y", []), ["'y'", "N+1"]),
    ("t-one-knot", "unicycle", _set("t", [0.0]), ["'t'", "at least 2"]),
    ("t-string-inside", "unicycle", _set_item("t", 2, "0.5"), ["'t'", "list of numbers"]),
    ("t-not-a-list", "unicycle", _set("t", "0 1 2"), ["'t'", "list of numbers"]),
    ("t-nested", "unicycle", _set("t", [[0.0, 1.0]]), ["'t'", "list of numbers"]),
    ("x-null", "unicycle", _set_item("x", 0, None), ["'x'", "list of numbers"]),
    ("theta-base-null", "omni", _set_item("theta_base", -1, None), ["'theta_base'"]),
    ("y-bool", "unicycle", _set_item("y", 1, True), ["'y'", "list of numbers"]),
    ("x-nan", "unicycle", _set_item("x", 1, float("nan")), ["'x'", "non-finite"]),
    ("theta-door-inf", "unicycle", _set_item("theta_door", 0, float("inf")), ["'theta_door'"]),
    (
        "controls-missing-omega-door",
        "unicycle",
        _del_control("omega_door"),
        ["controls.omega_door", "missing", "unicycle"],
    ),
    ("omni-missing-vy", "omni", _del_control("vy"), ["controls.vy", "missing", "omni"]),
    (
        "unicycle-controls-on-omni",
        "omni",
        lambda d: d.__setitem__("controls", valid_dict("unicycle")["controls"]),
        ["controls.vx", "missing"],
    ),
    (
        "control-wrong-length",
        "unicycle",
        lambda d: d["controls"]["v"].append(0.0),
        ["controls.v", "expected N = 5"],
    ),
    (
        "control-null",
        "omni",
        lambda d: d["controls"]["omega_base"].__setitem__(0, None),
        ["controls.omega_base"],
    ),
    ("controls-not-object", "unicycle", _set("controls", [1, 2, 3]), ["'controls'", "object"]),
    ("drive-tank", "unicycle", _set("drive", "tank"), ["drive", "'tank'"]),
    ("drive-null", "unicycle", _set("drive", None), ["drive", "None"]),
    ("drive-list", "unicycle", _set("drive", ["unicycle"]), ["drive", "['unicycle']"]),
    ("drive-object", "unicycle", _set("drive", {"type": "omni"}), ["drive"]),
    ("solve-time-string", "unicycle", _set("solve_time_s", "fast"), ["solve_time_s", "'fast'"]),
    ("solve-time-list", "unicycle", _set("solve_time_s", [1.0]), ["solve_time_s"]),
    ("solver-string", "unicycle", _set("solver", "ipopt"), ["solver", "'ipopt'"]),
    ("solver-list", "unicycle", _set("solver", [1, 2]), ["solver", "[1, 2]"]),
    ("scene-null", "unicycle", _set("scene", None), ["scene = None", "string"]),
    ("message-list", "unicycle", _set("message", ["x"]), ["message", "string"]),
    ("contacts-empty", "unicycle", _set("contacts", []), ["contacts = []", "leave the key out"]),
    (
        "contact-past-the-end",
        "unicycle",
        _set(
            "contacts",
            [
                {
                    "t_start": 0.1,
                    "t_end": 1e6,
                    "mode": "grasp",
                    "face": "start_side",
                    "distance": 0.5,
                }
            ],
        ),
        ["contacts[0]", "outside the plan's"],
    ),
]


def _write_json(path: Path, data: Any) -> Path:
    path.write_text(json.dumps(data), encoding="utf-8")  # NaN/Infinity written as such
    return path


@pytest.mark.parametrize(
    ("drive", "mutate", "fragments"),
    [pytest.param(dr, m, f, id=i) for i, dr, m, f in BAD_PLANS],
)
def test_load_plan_refuses_malformed_plan(
    drive: str, mutate: Mutation, fragments: list[str], tmp_path: Path
) -> None:
    data = valid_dict(drive)
    mutate(data)
    path = _write_json(tmp_path / "bad.json", data)
    with pytest.raises(PlanFileError) as info:
        load_plan(path)
    assert info.value.exit_code == 2
    assert isinstance(info.value, SceneError)
    message = str(info.value)
    assert message.startswith(f"{path}: ")
    for fragment in fragments:
        assert fragment in message, f"{fragment!r} not in {message!r}"


@pytest.mark.parametrize(
    "text",
    ["{not json", '{"t": [0, 1,]}', "", '{"t": [0, 1]', '{"status": "solved", "status": "failed"}'],
    ids=["garbage", "trailing-comma", "empty", "unclosed", "key-twice"],
)
def test_load_plan_refuses_invalid_json(text: str, tmp_path: Path) -> None:
    path = tmp_path / "broken.json"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(PlanFileError, match="invalid JSON") as info:
        load_plan(path)
    assert info.value.exit_code == 2
    assert str(path) in str(info.value)


@pytest.mark.parametrize("data", [[1, 2, 3], "plan", 3.5, None], ids=["list", "str", "num", "null"])
def test_load_plan_refuses_non_object(data: Any, tmp_path: Path) -> None:
    path = _write_json(tmp_path / "array.json", data)
    with pytest.raises(PlanFileError, match="JSON object") as info:
        load_plan(path)
    assert info.value.exit_code == 2


def test_load_plan_refuses_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "nope.json"
    with pytest.raises(PlanFileError, match="cannot read plan file") as info:
        load_plan(path)
    assert info.value.exit_code == 2
    assert str(path) in str(info.value)


def test_load_plan_refuses_non_utf8(tmp_path: Path) -> None:
    path = tmp_path / "latin1.json"
    path.write_bytes(b'{"scene": "caf\xe9"}')
    with pytest.raises(PlanFileError, match="UTF-8") as info:
        load_plan(path)
    assert info.value.exit_code == 2


# ---- 3. doorway verify on malformed plans -------------------------------------------------------


def _run_verify(scene: Path, plan: Path, capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    code = cli.main(["verify", str(scene), str(plan)])
    return code, capsys.readouterr().err


@pytest.mark.parametrize(
    ("mutate", "fragment"),
    [
        (_del("x"), "'x'"),
        (lambda d: d["x"].pop(), "'x'"),
        (_del_control("omega_door"), "controls.omega_door"),
        (_set_item("t", 0, "zero"), "'t'"),
        (_set_item("y", 0, None), "'y'"),
        (_set("drive", "tank"), "tank"),
        (_set("drive", ["omni"]), "drive"),
        (_set("solver", "ipopt"), "solver"),
    ],
    ids=["no-x", "short-x", "no-omega-door", "string-t", "null-y", "tank", "drive-list", "solver"],
)
def test_cli_verify_exits_2_on_malformed_plan(
    mutate: Mutation, fragment: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = valid_dict("unicycle")
    mutate(data)
    plan = _write_json(tmp_path / "bad.json", data)
    code, err = _run_verify(PUSH_LEFT, plan, capsys)
    assert code == 2
    assert err.startswith("doorway verify: error: ")
    assert str(plan) in err
    assert fragment in err


def test_cli_verify_exits_2_on_invalid_json(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plan = tmp_path / "broken.json"
    plan.write_text("{ this is not json", encoding="utf-8")
    code, err = _run_verify(PULL_OMNI, plan, capsys)
    assert code == 2
    assert "invalid JSON" in err


def test_cli_verify_exits_2_on_missing_plan(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plan = tmp_path / "missing.json"
    code, err = _run_verify(PUSH_LEFT, plan, capsys)
    assert code == 2
    assert str(plan) in err


def test_cli_verify_exits_2_on_bad_scene(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plan = tmp_path / "plan.json"
    save_plan(make_plan("unicycle"), plan)
    scene = tmp_path / "scene.toml"
    scene.write_text("robot = [\n", encoding="utf-8")
    code, err = _run_verify(scene, plan, capsys)
    assert code == 2
    assert "invalid TOML" in err
