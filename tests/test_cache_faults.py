"""The compile cache under faults (issue 14, items 1-3): read-only, full disk, truncated and
garbage entries, two processes compiling the same structure, a process killed, terminated or
interrupted mid-compile. Each ends in a correct plan and a clean cache.

The processes are real ``doorway`` runs on a fresh cache (each compiles: 0.5-8 s, as fast as
the machine's gcc); only the full disk is simulated (a write that fails with ENOSPC), as the
issue allows. The tests that must catch a compile in progress (a signal, a second process) use
the system's compiler behind a script that sleeps 3 s first (:func:`_slow_compiler`).
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import os
import shlex
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from doorway import load_scene
from doorway.planning import codegen, solvers
from doorway.planning.planner import plan

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SCENE = EXAMPLES / "push-left.toml"
CACHE_ENV = "DOORWAY_CACHE"


def _env(cache_dir: Path | None, tmpdir: Path | None = None, **extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != CACHE_ENV}
    env["MPLBACKEND"] = "Agg"
    if cache_dir is not None:
        env[CACHE_ENV] = str(cache_dir)
    if tmpdir is not None:
        tmpdir.mkdir(parents=True, exist_ok=True)
        env["TMPDIR"] = str(tmpdir)
    env.update(extra)
    return env


def _doorway(*args: str, env: dict[str, str], **kw) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "doorway.cli", *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
        **kw,
    )


def _assert_clean(folder: Path) -> None:
    """No debris, and every library matches the size and checksum written with it."""
    assert not list(folder.glob("*.part")), sorted(p.name for p in folder.iterdir())
    libs = sorted(folder.glob("*.so"))
    for lib in libs:
        data, written = lib.read_bytes(), lib.with_name(lib.name + ".sum").read_text()
        assert written == f"{len(data)} {hashlib.sha256(data).hexdigest()}", lib.name
    assert sorted(folder.glob("*.sum")) == sorted(lib.with_name(lib.name + ".sum") for lib in libs)


def _plans_and_verifies(tmp: Path, env: dict[str, str]) -> subprocess.CompletedProcess:
    out = tmp / "plan.json"
    done = _doorway("plan", str(SCENE), "-o", str(out), env=env)
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr
    check = _doorway("verify", str(SCENE), str(out), env=env)
    assert check.returncode == 0, check.stdout + check.stderr
    return done


def _read_only_dir(tmp_path: Path) -> Path:
    """A directory this process cannot create anything in (root ignores file modes: /sys)."""
    if os.geteuid() != 0:
        ro = tmp_path / "read-only"
        ro.mkdir()
        ro.chmod(0o555)
        return ro
    ro = Path("/sys")
    try:
        (ro / "doorway-probe").mkdir()
    except OSError:
        return ro
    (ro / "doorway-probe").rmdir()
    pytest.skip("no read-only directory available")


@pytest.fixture
def fresh_process_cache(monkeypatch, tmp_path):
    """This process's caches emptied, DOORWAY_CACHE a new folder; restored afterwards."""
    from doorway import cache

    folder = tmp_path / "cache"
    monkeypatch.setenv(CACHE_ENV, str(folder))
    monkeypatch.setattr(cache, "_fallback", None)
    codegen._BUILT.clear()
    solvers.clear_cache()
    yield folder
    codegen._BUILT.clear()
    solvers.clear_cache()


@pytest.mark.parametrize("via", ["DOORWAY_CACHE", "HOME"])
def test_a_read_only_cache_plans_with_one_warning(tmp_path, via):
    ro = _read_only_dir(tmp_path)
    if via == "HOME":
        env, named = _env(None, HOME=str(ro)), ro / ".cache" / "doorway"
    else:
        env, named = _env(ro / "cache"), ro / "cache"
    done = _plans_and_verifies(tmp_path, env)
    warnings = [ln for ln in done.stderr.splitlines() if "warning" in ln]
    assert len(warnings) == 1, done.stderr
    assert str(named) in warnings[0] and "DOORWAY_CACHE" in warnings[0]


def test_bench_with_a_read_only_cache_verifies_every_scene(tmp_path):
    ro = _read_only_dir(tmp_path)
    out = tmp_path / "bench"
    env = _env(ro / "cache")
    done = _doorway("bench", "--n", "2", "--workers", "1", "-o", str(out), env=env)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "crash" not in (out / "results.csv").read_text()


def test_a_full_disk_falls_back_and_leaves_no_debris(fresh_process_cache, monkeypatch):
    from doorway import cache

    real_open = open

    class Full:  # a file on a full disk: half the bytes land, then ENOSPC
        def __init__(self, path, mode):
            self.fh = real_open(path, mode)

        def write(self, data):
            self.fh.write(data[: len(data) // 2])
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.fh.close()

    monkeypatch.setattr(cache, "open", Full, raising=False)
    scene = load_scene(SCENE)
    with pytest.warns(RuntimeWarning, match="disk is full"):
        result = plan(scene)
    assert result.status == "solved", result.message
    folder = fresh_process_cache
    assert not list(folder.glob("*.part")) and not list(folder.glob("*.so"))
    used = codegen._BUILT and next(iter(v for v in codegen._BUILT.values() if v))
    assert used and Path(used).is_relative_to(cache._fallback)


@pytest.fixture(scope="module")
def warm_cache(tmp_path_factory) -> Path:
    """A cache folder holding push-left's compiled libraries (compiled once for this module)."""
    folder = tmp_path_factory.mktemp("warm") / "cache"
    _plans_and_verifies(folder.parent, _env(folder))
    assert list(folder.glob("*.so"))
    return folder


@pytest.mark.parametrize("damage", ["truncated", "garbage", "no checksum"])
def test_a_damaged_entry_is_replaced(warm_cache, tmp_path, damage):
    folder = tmp_path / "cache"
    shutil.copytree(warm_cache, folder)
    rng = np.random.default_rng(0)
    for lib in folder.glob("*.so"):
        data = lib.read_bytes()
        if damage == "truncated":  # as after a crash mid-copy: the loader dies with SIGBUS
            lib.write_bytes(data[: len(data) // 3])
        elif damage == "garbage":
            lib.write_bytes(bytes(rng.integers(0, 256, len(data), dtype=np.uint8)))
        else:
            lib.with_name(lib.name + ".sum").unlink(missing_ok=True)
    done = _plans_and_verifies(tmp_path, _env(folder))
    assert "compiling the NLP" in done.stderr  # rebuilt, not loaded
    _assert_clean(folder)


def test_two_processes_compiling_the_same_structure(tmp_path):
    folder = tmp_path / "cache"
    env = _env(folder, CC=_slow_compiler(tmp_path / "bin"))  # both still compiling together
    procs = [
        subprocess.Popen(
            [sys.executable, "-m", "doorway.cli", "plan", str(SCENE), "-o", str(tmp_path / f"{i}")],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        for i in range(2)
    ]
    errs = [p.communicate(timeout=300)[1] for p in procs]
    assert [p.returncode for p in procs] == [0, 0], errs
    assert all("compiling the NLP" in e for e in errs)  # both compiled: neither saw the other's
    _assert_clean(folder)
    _plans_and_verifies(tmp_path, env)  # and the result loads


def _default_ctrl_c() -> None:
    # a job started in the background by a shell inherits SIGINT ignored (and so would Python
    # and the doorway under test): the test wants the interactive default
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _slow_compiler(folder: Path) -> str:
    """A C compiler that takes 3 s longer to compile (not to say its version): the system's,
    behind a shell script that sleeps first. A real compile of a small structure can take under
    half a second, so a signal sent after the notice could otherwise find the run done."""
    cc = codegen.compiler()
    if cc is None:
        pytest.skip("no C compiler")
    folder.mkdir(parents=True, exist_ok=True)
    script = folder / "slow-cc"
    # the compiler runs in a session of its own (cache.compile_library): its pid, written next
    # to the script, is the group a test kills when it has killed doorway itself
    script.write_text(
        '#!/bin/sh\necho $$ > "$(dirname "$0")/pid"\n'
        f'case " $* " in *" -o "*) sleep 3 ;; esac\nexec {shlex.quote(cc)} "$@"\n'
    )
    script.chmod(0o755)
    return str(script)


def _kill_compiler(folder: Path) -> None:
    """Stop what :func:`_slow_compiler`'s script in ``folder`` left running (a SIGKILL of the
    doorway process does not reach its compiler, as it would not on a user's machine)."""
    with contextlib.suppress(FileNotFoundError, ValueError, ProcessLookupError, PermissionError):
        os.killpg(int((folder / "pid").read_text()), signal.SIGKILL)


def _start_and_wait_for_compile(env: dict[str, str]) -> subprocess.Popen:
    proc = subprocess.Popen(
        [sys.executable, "-m", "doorway.cli", "plan", str(SCENE)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_ctrl_c,
    )
    deadline = time.monotonic() + 60.0
    assert proc.stderr is not None
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        if "compiling the NLP" in line:
            time.sleep(0.5)  # into the derivation or the C compiler
            return proc
        if not line and proc.poll() is not None:
            break
    proc.kill()
    proc.wait()
    raise AssertionError("no notice that a compile is running")


def test_a_process_killed_mid_compile_leaves_a_clean_cache(tmp_path):
    folder = tmp_path / "cache"
    slow = _slow_compiler(tmp_path / "bin")
    proc = _start_and_wait_for_compile(_env(folder, tmp_path / "tmp", CC=slow))
    proc.kill()
    proc.wait()
    _kill_compiler(tmp_path / "bin")
    (folder / "doorway_nlp_x.so.999999999.part").parent.mkdir(parents=True, exist_ok=True)
    (folder / "doorway_nlp_x.so.999999999.part").write_bytes(b"")  # a dead process's debris
    _plans_and_verifies(tmp_path, _env(folder))
    _assert_clean(folder)


@pytest.mark.parametrize(
    ("sig", "code", "said"),
    [(signal.SIGTERM, 143, "terminated"), (signal.SIGINT, 130, "interrupted")],
)
def test_an_interrupted_compile_removes_its_files(tmp_path, sig, code, said):
    folder, tmp = tmp_path / "cache", tmp_path / "tmp"
    proc = _start_and_wait_for_compile(_env(folder, tmp, CC=_slow_compiler(tmp_path / "bin")))
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == code, err
    assert "Traceback" not in err and err.strip().endswith(said), err
    assert not list(tmp.iterdir()), list(tmp.iterdir())  # no generated C left in TMPDIR
    if folder.exists():
        _assert_clean(folder)


def test_pruning_removes_the_debris_of_dead_processes(tmp_path):
    old_style = tmp_path / "tmpab12cd.part"  # what interrupted compiles left before
    dead = tmp_path / "doorway_nlp_abc.so.999999999.part"
    live = tmp_path / f"doorway_nlp_abc.so.{os.getpid()}.part"  # being written right now
    orphan = tmp_path / "doorway_nlp_gone.so.sum"
    for f in (old_style, dead, live, orphan):
        f.write_bytes(b"")
    codegen._prune(tmp_path, keep=tmp_path / "none.so")
    assert sorted(f.name for f in tmp_path.iterdir()) == [live.name]


def test_the_tracker_and_the_planner_share_one_cache(monkeypatch, tmp_path):
    from doorway.base_tracker import jit_cache_dir

    monkeypatch.setenv(CACHE_ENV, str(tmp_path))
    assert jit_cache_dir() == codegen.cache_dir() == tmp_path
    monkeypatch.delenv(CACHE_ENV)
    assert jit_cache_dir() == codegen.cache_dir() == Path.home() / ".cache" / "doorway"


def test_a_broken_compiler_falls_back_to_the_virtual_machine(fresh_process_cache, monkeypatch):
    monkeypatch.setenv("CC", "false")  # exits 1 without writing anything
    monkeypatch.setattr(codegen.shutil, "which", lambda name: f"/bin/{name}")
    with pytest.warns(RuntimeWarning, match="could not compile the NLP"):
        result = plan(load_scene(SCENE))
    assert result.status == "solved", result.message
    assert not fresh_process_cache.exists() or not list(fresh_process_cache.iterdir())
