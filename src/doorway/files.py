"""Reading the project's text files with errors that say which file and why."""

from __future__ import annotations

from pathlib import Path

from .exceptions import SceneError

MAX_BYTES = 64 * 1024 * 1024  # [B] largest scene or plan file read (a plan of the largest
# horizon, 5000 steps, is about 2 MB); a device such as /dev/zero would be read for ever


def read_text(path: Path, what: str, error: type[SceneError]) -> str:
    """The UTF-8 text of ``path``; ``error`` (naming ``what``, e.g. "scene file") otherwise."""
    try:
        with path.open("rb") as fh:
            raw = fh.read(MAX_BYTES + 1)
        if len(raw) > MAX_BYTES:
            raise error(
                f"{path}: the {what} is larger than {MAX_BYTES // 2**20} MiB; is it the right file?"
            )
        return raw.decode("utf-8-sig")  # a leading byte-order mark is dropped
    except OSError as exc:
        raise error(f"{path}: cannot read {what} ({exc.strerror}); check the path") from exc
    except UnicodeDecodeError as exc:
        raise error(
            f"{path}: cannot read {what}: not UTF-8 text ({exc.reason} at byte {exc.start})"
        ) from exc
