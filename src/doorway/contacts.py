"""The contact schedule: when the robot touches the door, how, which face, and where.

A plan carries its schedule as a list of :class:`Contact` records (the ``"contacts"`` key of
the plan JSON). ``start_side`` is the panel face that looks at the start when the door is
closed, ``goal_side`` the other one; ``distance`` is the contact point's distance from the
hinge along the panel [m]. The planner writes one ``grasp`` of the ``start_side`` handle, from
the door's first motion to its last, or on a pull door a switch: that grasp, then a ``grasp`` of
the ``goal_side`` handle (a ``push`` of that face on a door without one,
:mod:`doorway.planning.switch_guess`). The verifier checks the schedule
on its own fine grid (:func:`doorway.verify.check_contact`): a grasp is made at the handle of a
face that has one (``[door] handles``); the door moves only during a contact; the contact point
stays within reach of the arm mount, and the mount on the side of the panel that the contacted
face looks at; a push only pushes.
"""

from __future__ import annotations

import math
import reprlib
from dataclasses import dataclass
from typing import Any

import numpy as np

from .exceptions import PlanFileError

MODES = ("grasp", "push")
FACES = ("start_side", "goal_side")


@dataclass(frozen=True)
class Contact:
    """One contact of the schedule, held over ``[t_start, t_end]`` [s] of plan time."""

    t_start: float  # [s]
    t_end: float  # [s]
    mode: str  # "grasp" (the handle is held) or "push" (the panel is pushed, not held)
    face: str  # "start_side" or "goal_side"
    distance: float  # [m] contact point from the hinge along the panel

    @property
    def face_sign(self) -> int:
        """+1 for the start-side face, -1 for the other."""
        return 1 if self.face == "start_side" else -1

    def covers(self, t: np.ndarray, tol: float = 1e-9) -> np.ndarray:
        """Which times ``t`` [s] lie within the contact."""
        return (t >= self.t_start - tol) & (t <= self.t_end + tol)

    def to_dict(self) -> dict[str, Any]:
        return {
            "t_start": self.t_start,
            "t_end": self.t_end,
            "mode": self.mode,
            "face": self.face,
            "distance": self.distance,
        }

    @classmethod
    def from_dict(cls, data: Any, where: str) -> Contact:
        """A contact from its JSON object; ``where`` names it in errors."""
        if not isinstance(data, dict):
            raise PlanFileError(f"{where} = {reprlib.repr(data)} must be an object")
        unknown = sorted(set(data) - {"t_start", "t_end", "mode", "face", "distance"})
        if unknown:
            raise PlanFileError(f"{where}: unknown key '{unknown[0]}'")

        def number(key: str) -> float:
            v = data.get(key)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise PlanFileError(f"{where}.{key} = {reprlib.repr(v)} must be a finite number")
            return float(v)

        def choice(key: str, options: tuple[str, ...]) -> str:
            v = data.get(key)
            if v not in options:
                raise PlanFileError(
                    f"{where}.{key} = {reprlib.repr(v)} must be one of {', '.join(options)}"
                )
            return str(v)

        c = cls(number("t_start"), number("t_end"), choice("mode", MODES),
                choice("face", FACES), number("distance"))  # fmt: skip
        if c.t_end < c.t_start:
            raise PlanFileError(
                f"{where}: t_end = {c.t_end:g} s is before t_start = {c.t_start:g} s"
            )
        if c.distance < 0.0:
            raise PlanFileError(
                f"{where}.distance = {c.distance:g} m must be >= 0 (from the hinge)"
            )
        return c


def contacts_from_json(raw: Any, source: str) -> tuple[Contact, ...]:
    """The ``"contacts"`` list of a plan file, in time order and not overlapping."""
    if not isinstance(raw, list):
        raise PlanFileError(f"{source}: contacts = {reprlib.repr(raw)} must be a list")
    out = tuple(Contact.from_dict(c, f"{source}: contacts[{i}]") for i, c in enumerate(raw))
    for i in range(1, len(out)):
        if out[i].t_start < out[i - 1].t_end:
            raise PlanFileError(
                f"{source}: contacts[{i}] starts at {out[i].t_start:g} s, before contacts[{i - 1}] "
                f"ends ({out[i - 1].t_end:g} s): contacts are listed in time order, one at a time"
            )
    return out


def single_grasp(window: tuple[float, float] | None, distance: float) -> tuple[Contact, ...]:
    """The start-side handle held over ``window`` (first, last time the door moves) [s]; no
    contact for a plan that never moves the door."""
    if window is None:
        return ()
    return (Contact(float(window[0]), float(window[1]), "grasp", "start_side", float(distance)),)
