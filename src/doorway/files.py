"""Reading the project's text files with errors that say which file and why."""

from __future__ import annotations

from pathlib import Path

from .exceptions import SceneError


def read_text(path: Path, what: str, error: type[SceneError]) -> str:
    """The UTF-8 text of ``path``; ``error`` (naming ``what``, e.g. "scene file") otherwise."""
    try:
        return path.read_text(encoding="utf-8-sig")  # a leading byte-order mark is dropped
    except OSError as exc:
        raise error(f"{path}: cannot read {what} ({exc.strerror}); check the path") from exc
    except UnicodeDecodeError as exc:
        raise error(
            f"{path}: cannot read {what}: not UTF-8 text ({exc.reason} at byte {exc.start})"
        ) from exc
