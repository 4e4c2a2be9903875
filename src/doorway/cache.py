"""The one on-disk cache of compiled libraries (planner NLPs and tracker functions).

Every library lives in :func:`cache_dir` (``$DOORWAY_CACHE``, default ``~/.cache/doorway``)
beside a small ``<name>.sum`` file holding its size and SHA-256, written with it. An entry is
loaded only when both agree (a truncated or foreign file would crash the process in the dynamic
loader, e.g. with ``Bus error``); a damaged entry is removed and built again.

Writes are atomic (a unique ``.part`` file renamed into place) so parallel processes never load
a half-written file, and a ``.part`` left by a killed process is removed by the next prune.
When the cache cannot be written (a read-only home, a full disk) libraries go to a temporary
directory of this process, removed at exit, and one warning names the cache and the reason.
"""

from __future__ import annotations

import atexit
import contextlib
import errno
import hashlib
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

CACHE_ENV = "DOORWAY_CACHE"  # the cache directory (default ~/.cache/doorway)
COMPILE_ENV = "DOORWAY_COMPILE"  # "0" disables compilation (CasADi's virtual machine instead)
OPTIMIZE_ENV = "DOORWAY_CFLAGS"  # the planner NLPs' optimisation flags (default "-O1")
STALE_PART_S = 3600.0  # [s] a .part file older than this is debris even if its pid is alive

_fallback: Path | None = None  # this process's temporary cache (when the real one is unwritable)


def cache_dir() -> Path:
    """The cache directory: ``$DOORWAY_CACHE`` or ``~/.cache/doorway``."""
    root = os.environ.get(CACHE_ENV)
    return Path(root) if root else Path.home() / ".cache" / "doorway"


def notice(message: str) -> None:
    """One line on stderr about work that takes a while (a compile)."""
    print(f"doorway: {message}", file=sys.stderr, flush=True)


def _sum_path(lib: Path) -> Path:
    return lib.with_name(lib.name + ".sum")


def _digest(data: bytes) -> str:
    return f"{len(data)} {hashlib.sha256(data).hexdigest()}"


def lookup(name: str) -> Path | None:
    """The verified library ``name`` in the cache (or this process's fallback), else None.

    A library whose size or checksum disagrees with its ``.sum`` (or that has none) is removed
    (best effort) and None is returned, so the caller builds it again.
    """
    for folder in (cache_dir(), _fallback):
        if folder is None:
            continue
        lib = folder / name
        try:
            data = lib.read_bytes()
        except OSError:
            continue
        try:
            ok = _sum_path(lib).read_text(encoding="ascii").strip() == _digest(data)
        except (OSError, UnicodeDecodeError):
            ok = False
        if ok:
            with contextlib.suppress(OSError):  # recently used: kept by pruning
                os.utime(lib)
            return lib
        for f in (lib, _sum_path(lib)):  # damaged: rebuilt by the caller
            with contextlib.suppress(OSError):
                f.unlink(missing_ok=True)
    return None


def _write_atomic(data: bytes, target: Path, mode: int) -> None:
    part = target.with_name(f"{target.name}.{os.getpid()}.part")
    try:
        with open(part, "wb") as fh:
            fh.write(data)
        part.chmod(mode)
        part.replace(target)
    finally:
        with contextlib.suppress(OSError):
            part.unlink(missing_ok=True)


def store(built: Path, name: str) -> Path:
    """Put the freshly built library ``built`` into the cache as ``name``; its final path.

    On any error writing the cache the library goes to this process's temporary directory, with
    one warning (per process) that names the cache and the reason.
    """
    data = built.read_bytes()
    folder = cache_dir()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        lib = folder / name
        _write_atomic(_digest(data).encode(), _sum_path(lib), 0o644)  # first: a lib never
        _write_atomic(data, lib, 0o755)  # appears without its checksum
        return lib
    except OSError as exc:
        _warn_unwritable(folder, exc)
    lib = _fallback_dir() / name
    shutil.copyfile(built, lib)
    lib.chmod(0o755)
    _sum_path(lib).write_text(_digest(data), encoding="ascii")
    return lib


def _warn_unwritable(folder: Path, exc: OSError) -> None:
    if _fallback is not None:  # warned already
        return
    why = "the disk is full" if exc.errno == errno.ENOSPC else (exc.strerror or str(exc))
    warnings.warn(
        f"the compile cache {folder} cannot be written ({why}); compiled problems are kept in a "
        f"temporary directory for this run only. Set {CACHE_ENV} to a writable directory to "
        "compile once per machine",
        RuntimeWarning,
        stacklevel=3,
    )


def _fallback_dir() -> Path:
    global _fallback
    if _fallback is None:
        _fallback = Path(tempfile.mkdtemp(prefix="doorway-cache-"))
        atexit.register(shutil.rmtree, _fallback, True)
    return _fallback


def compile_library(cc: str, flags: tuple[str, ...], source: Path, out: Path) -> str:
    """Compile C ``source`` into the shared library ``out``; the compiler's error text or ""."""
    env = {**os.environ, "TMPDIR": str(out.parent)}  # the compiler's own temporary files too
    try:
        proc = subprocess.Popen(
            [cc, *flags, str(source), "-o", str(out), "-lm"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
            start_new_session=True,  # its own process group: stopped as a whole below
        )
    except OSError as exc:
        return str(exc)
    try:
        _, err = proc.communicate()
    except BaseException:  # Ctrl-C, SIGTERM: stop the compiler and its children, then go
        with contextlib.suppress(OSError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        raise
    return "" if proc.returncode == 0 else (err.strip() or f"exit {proc.returncode}")


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True
    return True


def remove_debris(folder: Path) -> None:
    """Remove ``.part`` files of dead processes (or older than :data:`STALE_PART_S`) and
    ``.sum`` files whose library is gone."""
    now = time.time()
    for part in folder.glob("*.part"):
        pid = part.name.rsplit(".", 2)[-2] if part.name.count(".") >= 2 else ""
        with contextlib.suppress(OSError):
            stale = now - part.stat().st_mtime > STALE_PART_S
            if stale or not pid.isdigit() or not _pid_alive(int(pid)):
                part.unlink(missing_ok=True)
    for s in folder.glob("*.sum"):
        if not s.with_name(s.name[: -len(".sum")]).exists():
            with contextlib.suppress(OSError):
                s.unlink(missing_ok=True)


def forget(lib: Path) -> None:
    """Remove the library ``lib`` and its checksum (best effort)."""
    for f in (lib, _sum_path(lib)):
        with contextlib.suppress(OSError):
            f.unlink(missing_ok=True)
