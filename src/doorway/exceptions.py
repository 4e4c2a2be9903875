"""One exception root; every message says what went wrong and what to do next."""

from __future__ import annotations


class DoorwayError(Exception):
    """Root of every error raised on purpose by doorway."""

    exit_code = 1


class SceneError(DoorwayError):
    """A scene (or plan) file is malformed: a key is missing, has a wrong type or a bad value.

    Raised before any solving. The CLI exits with code 2.
    """

    exit_code = 2


class PlanFileError(SceneError):
    """A plan file cannot be read back (bad JSON, missing or inconsistent arrays)."""


class PlanningError(DoorwayError):
    """The planner could not produce a plan that passes verification. The CLI exits with code 1."""

    exit_code = 1


class UsageError(DoorwayError):
    """A command-line option has a bad value (out of range, not finite, an unwritable output).

    Raised before any work. The CLI exits with code 2, as for a bad file.
    """

    exit_code = 2
