"""What every run folder (``zeroplay selfplay``'s and ``zeroplay pg``'s) shares: one command
at a time (a lock taken before anything is written), files written whole and durably
(temporary name, fsync, rename, fsync of the folder), ``state.json`` as the single commit
point, the test hooks that stop a run at each write, Ctrl-C held while files are written,
the check of a resumed run's configuration against the one recorded, the run's own clock, and
the clean-up of files the committed state no longer names."""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict
from pathlib import Path
from typing import Any

from zeroplay.util.errors import UserError
from zeroplay.util.files import atomic_write_bytes, copy_file, fsync_directory, write_text  # noqa: F401

STATE_FILE = "state.json"
CONFIG_FILE = "config.toml"
METRICS_FILE = "metrics.jsonl"
CONFIG_CHANGES_FILE = "config_changes.jsonl"
OVERRIDE_FLAG = "--override-config"

# Test hooks, "POINT:ITERATION" (e.g. "training:2", "saving:state:2"): at that point the
# run sends itself SIGINT (INTERRUPT_AT), or dies at once as under kill -9 (CRASH_AT), so
# interruption tests do not depend on timing.
INTERRUPT_AT_ENV = "ZEROPLAY_INTERRUPT_AT"
CRASH_AT_ENV = "ZEROPLAY_CRASH_AT"


class RunFolderError(UserError):
    """A run folder that cannot be started or resumed (reported in one line)."""


def reached(point: str, iteration: int) -> None:
    """A test hook: interrupt or kill the run here when the environment asks."""
    here = f"{point}:{iteration}"
    if os.environ.get(INTERRUPT_AT_ENV) == here:
        os.kill(os.getpid(), signal.SIGINT)
    if os.environ.get(CRASH_AT_ENV) == here:
        os._exit(137)  # no cleanup, no flush: what kill -9 leaves


@contextlib.contextmanager
def interrupts_deferred() -> Iterator[None]:
    """Hold Ctrl-C and SIGTERM until the block ends, then stop: the files of an iteration are
    written as a whole or not at all (a kill -9 can still cut in; see ``commit``)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    received: list[int] = []
    previous = {sig: signal.signal(sig, lambda signum, frame: received.append(signum))
                for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if received:
        raise KeyboardInterrupt


@contextlib.contextmanager
def folder_lock(folder: Path, command: str = "selfplay") -> Iterator[None]:
    """Hold the run folder for one command, making it first if it is not there: a second
    command on the same folder stops with one line before it writes anything (the lock goes
    with the process, kill -9 included), and so does a folder that cannot be made or
    written in. A folder made here and left empty (the run was refused) is removed again."""
    folder = Path(folder)
    made = not folder.exists()
    make_folder(folder)
    handle = os.open(folder, os.O_RDONLY)
    try:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RunFolderError(f"{folder} is in use by another zeroplay {command}; wait "
                                 "for it, or stop it (Ctrl-C) first") from None
        try:
            require_writable(folder)  # under the lock: no other command cleans up its probe
            yield
        finally:
            if made and not any(folder.iterdir()):
                folder.rmdir()
    finally:
        os.close(handle)


def make_folder(folder: Path) -> None:
    """Make the run folder (and its parents) if it is not there; a ``RunFolderError`` in one
    line when that cannot be (a file there, a parent that is a file, ``/proc/...``)."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise RunFolderError(f"{folder} is a file, not a run folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise RunFolderError(f"{folder}: cannot make the run folder "
                             f"({error.strerror or error})") from None


def require_writable(folder: Path) -> None:
    """A ``RunFolderError`` in one line now when this process cannot write in ``folder``,
    rather than an errno after an iteration's work. A file is made and removed to find out
    (permissions, ACLs and read-only mounts alike; ``os.access`` misses the last)."""
    probe = Path(folder) / f".writable.tmp{os.getpid()}"  # a temporary file's name
    try:
        os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
    except OSError as error:
        raise RunFolderError(f"{folder}: cannot write in the run folder "
                             f"({error.strerror or error})") from None
    probe.unlink()


def target_iteration(requested: int | None, configured: int, done: int, folder: Path,
                     flag: str = "--iterations") -> int:
    """The iteration a resumed command trains to: ``requested`` (``--iterations``), else the
    configuration's. A run already past it is refused in one line (training on to an
    iteration behind it would silently do nothing)."""
    target = requested or configured
    if target < done:
        asked = (f"{flag} {target}" if requested
                 else f"its configured {target} iterations")
        raise RunFolderError(f"{folder} holds a run already at iteration {done}, past "
                             f"{asked}; pass {flag} N with N > {done} to train on")
    return target


def recorded_config(folder: Path, error: type[UserError] = RunFolderError) -> str | None:
    """The text of the configuration recorded in ``folder`` (``config.toml``), or None where
    a run can start: no folder yet, or an empty one. A file in the folder's place, or a
    folder that holds files but no run, is refused in one line (as ``error``)."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise error(f"{folder} is a file, not a run folder")
    path = folder / CONFIG_FILE
    if path.exists():
        return path.read_text()
    if folder.exists() and any(folder.iterdir()):
        raise error(f"{folder} is not empty and holds no run (no {CONFIG_FILE})")
    return None


def committed_iteration(folder: Path) -> int:
    """The iteration ``state.json`` commits to (0 before the first commit)."""
    return int((read_state(folder) or {}).get("iteration", 0))


class RunClock:
    """A run's own time: what earlier sessions committed plus this one's since it began
    opening the folder, loading and commits included (time stopped is not counted)."""

    def __init__(self) -> None:
        self.opened = time.perf_counter()
        self.before = 0.0  # seconds the committed state records

    def resume(self, seconds: float) -> None:
        self.before = float(seconds)

    def seconds(self) -> float:
        return self.before + time.perf_counter() - self.opened


def without_negative_zero(value: Any) -> Any:
    """``value`` with every -0.0 made 0.0 (adding +0.0 does that and nothing else)."""
    if isinstance(value, float):
        return value + 0.0
    if isinstance(value, dict):
        return {key: without_negative_zero(v) for key, v in value.items()}
    if isinstance(value, list | tuple):
        return [without_negative_zero(v) for v in value]
    return value


def write_jsonl(path: Path, records: list[dict]) -> None:
    write_text(path, "".join(json.dumps(without_negative_zero(r)) + "\n" for r in records))


def read_jsonl(path: Path, up_to: int) -> list[dict]:
    """The records of ``path`` (if any) of iterations up to ``up_to``: later ones were
    written by an iteration that never committed."""
    if not path.exists():
        return []
    lines = [json.loads(line) for line in path.read_text().splitlines() if line]
    return [r for r in lines if r["iteration"] <= up_to]


def read_state(folder: Path) -> dict | None:
    """The committed state (None before the first commit)."""
    path = Path(folder) / STATE_FILE
    return json.loads(path.read_text()) if path.exists() else None


def commit(folder: Path, state: dict) -> None:
    """Write ``state.json``: the commit point. Every file it names was written (durably)
    before it; a resumed run reads only what it names."""
    write_text(Path(folder) / STATE_FILE, json.dumps(state, indent=1))


def remove_files_not_named(folder: Path, patterns: tuple[str, ...], keep: set[str]) -> None:
    """Remove the files of ``folder`` that match ``patterns`` and are not in ``keep`` (the
    names the committed state holds): older versions, and those of an uncommitted save."""
    for pattern in patterns:
        for path in Path(folder).glob(pattern):
            if path.name not in keep:
                path.unlink()


def remove_temporary_files(folder: Path) -> None:
    """The temporary files of writes a crash cut short."""
    for path in [*Path(folder).glob(".*.tmp*"), *Path(folder).glob("*/.*.tmp*")]:
        path.unlink()


def require_file(folder: Path, name: str, what: str,
                 error: type[UserError] = RunFolderError) -> Path:
    """``folder / name``, which the committed state names; a one-line ``error`` if it is
    gone (rather than a silent fresh start of what it held)."""
    path = Path(folder) / name
    if not path.exists():
        raise error(f"{folder}: {STATE_FILE} names {name} ({what}), which is "
                             "missing; restore it, or start a new run")
    return path


def _flat(value: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(value, dict):
        out: dict[str, Any] = {}
        for key, v in value.items():
            out.update(_flat(v, f"{prefix}{key}."))
        return out
    return {prefix[:-1]: value}


def config_differences(stored: Any, given: Any) -> dict[str, list]:
    """The settings (dotted names, e.g. ``selfplay.simulations``) in which two
    configurations (dataclasses) differ, each with its stored and given value."""
    old, new = _flat(asdict(stored)), _flat(asdict(given))
    return {key: [old.get(key), new.get(key)] for key in [*old, *new.keys() - old.keys()]
            if old.get(key) != new.get(key)}


def check_resumed_config(folder: Path, stored: Any, given: Any | None, override: bool,
                         config_text: Callable[[Any], str],
                         fixed: tuple[str, ...] = ("network",),
                         error: type[UserError] = RunFolderError) -> Any:
    """The configuration a resumed run goes on with: the stored one when none is given or
    the given one is the same; else, with ``override``, the given one, recorded in the run
    folder (``config_changes.jsonl``, ``config.toml``); else a one-line refusal naming the
    settings that differ (as ``error``). Settings under ``fixed`` (the network's shape)
    never change. A change is recorded with the iteration committed when it was made."""
    if given is None:
        return stored
    changes = config_differences(stored, given)
    if not changes:
        return stored
    if not override:
        raise error(f"{folder} holds a run with another configuration "
                             f"({', '.join(changes)} differ); resume without the new "
                             f"settings, or pass {OVERRIDE_FLAG} to go on with them")
    frozen = [key for key in changes if key.split(".")[0] in fixed]
    if frozen:
        raise error(f"{folder} holds a run whose {', '.join(frozen)} cannot change "
                             "(its checkpoints have that shape); start a new run")
    iteration = committed_iteration(folder)
    path = Path(folder) / CONFIG_CHANGES_FILE
    history = read_jsonl(path, up_to=iteration)
    write_jsonl(path, [*history, {"iteration": iteration, "changes": changes}])
    write_text(Path(folder) / CONFIG_FILE, config_text(given))
    return given


def duration(seconds: float) -> str:
    minutes, seconds = divmod(round(seconds), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}h{minutes:02d}m" if hours else f"{minutes}m{seconds:02d}s"
