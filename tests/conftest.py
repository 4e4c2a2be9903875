"""Shared fixtures: example scenes and their plans, solved once per test session."""

import os
from pathlib import Path

# the planner's NLP libraries compiled at -O0: ~3 s per structure instead of ~8 s on 2 cores
# (the suite builds ~45), solves ~1.3x slower; a library's key holds its flags (codegen)
os.environ.setdefault("DOORWAY_CFLAGS", "-O0")

import pytest

from doorway import load_scene, plan

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.fixture(scope="session")
def examples_dir() -> Path:
    return EXAMPLES


_PLANS: dict = {}


@pytest.fixture(scope="session")
def solved():
    """``solved(name)`` -> (scene, plan) for an example, planned once and cached."""

    def get(name: str):
        if name not in _PLANS:
            scene = load_scene(EXAMPLES / f"{name}.toml")
            _PLANS[name] = (scene, plan(scene))
        return _PLANS[name]

    return get
