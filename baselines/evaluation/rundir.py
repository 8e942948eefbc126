"""Run directories owned by one runner at a time, and the exit codes of the baselines CLIs
(floor 7).

A command that writes a run directory (``leaderboard``, ``merge``, ``tune``, ``train_ppo``,
``reproduce_paper``, ``ppo_report``) holds :class:`RunLock` on it: ``OUT/.lock``, a JSON file
naming the host, the PID, the command and a heartbeat (refreshed every
:data:`HEARTBEAT_S` seconds by a daemon thread), created with ``O_EXCL`` and removed on exit.
A lock is stale, and is taken over, when its PID is gone on this host or its heartbeat is older
than :data:`STALE_AFTER_S` (a runner on another host of shared storage, e.g. the Ray backend's
driver on another node). A second runner fails at once with :class:`RunDirBusy`.

:func:`claim` also refuses to start afresh over an existing run unless asked
(``--overwrite``); ``--resume`` continues it. Exit codes (:func:`cli`): 0 ok, 1 infeasible or
failed episodes, 2 bad input or usage, 3 internal error (one line on stderr naming the file
that holds the traceback).
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import os
import socket
import sys
import tempfile
import threading
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

__all__ = [
    "EXIT_FAILED",
    "EXIT_INTERNAL",
    "EXIT_OK",
    "EXIT_USAGE",
    "HEARTBEAT_S",
    "LOCK_NAME",
    "STALE_AFTER_S",
    "RunDirBusy",
    "RunDirError",
    "RunLock",
    "check_out_dir",
    "claim",
    "cli",
    "lock_is_stale",
    "read_lock",
]

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERNAL = 0, 1, 2, 3
LOCK_NAME = ".lock"
HEARTBEAT_S = 5.0
STALE_AFTER_S = 60.0


class RunDirError(ValueError):
    """A run directory cannot be used as asked (exists without --overwrite/--resume, not a
    directory, a resume with different settings): a user error, exit 2."""


class RunDirBusy(RunDirError):
    """Another live runner owns the run directory."""


def _now() -> float:
    return time.time()


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OSError:
        return False
    return True


def read_lock(path: Path) -> dict[str, Any] | None:
    """The lock file's content (None: no lock; ``{}``: unreadable, e.g. half written)."""
    try:
        text = path.read_text()
    except FileNotFoundError:
        return None
    except OSError:
        return {}
    try:
        doc = json.loads(text)
    except json.JSONDecodeError:
        return {}
    return doc if isinstance(doc, dict) else {}


def lock_is_stale(doc: dict[str, Any], stale_after_s: float = STALE_AFTER_S) -> bool:
    """True when the lock's owner is gone: its PID is not alive on this host, or its heartbeat
    is older than ``stale_after_s`` (any host; a half-written lock is judged by its age)."""
    if doc.get("host") == socket.gethostname() and isinstance(doc.get("pid"), int):
        if not _pid_alive(doc["pid"]):
            return True
    beat = doc.get("heartbeat")
    return not isinstance(beat, (int, float)) or _now() - float(beat) > stale_after_s


class RunLock:
    """Exclusive ownership of a run directory (a context manager; see the module docstring)."""

    def __init__(
        self,
        directory: str | Path,
        command: str | None = None,
        heartbeat_s: float = HEARTBEAT_S,
        stale_after_s: float = STALE_AFTER_S,
        name: str = LOCK_NAME,
    ):
        self.dir = Path(directory)
        self.path = self.dir / name
        self.command = command
        self.heartbeat_s = float(heartbeat_s)
        self.stale_after_s = float(stale_after_s)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._doc: dict[str, Any] = {}

    def _content(self) -> str:
        self._doc["heartbeat"] = _now()
        return json.dumps(self._doc, indent=2) + "\n"

    def acquire(self) -> RunLock:
        self._doc = {
            "host": socket.gethostname(),
            "pid": os.getpid(),
            "command": self.command,
            "started": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
            "token": f"{socket.gethostname()}:{os.getpid()}:{time.monotonic_ns()}",
        }
        for _ in range(3):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                fd = -1
            if fd < 0:
                doc = read_lock(self.path)
                if doc is None:
                    continue  # released meanwhile
                age = _now() - os.path.getmtime(self.path) if self.path.exists() else 0.0
                if doc == {} and age < self.stale_after_s:
                    doc = {"heartbeat": _now() - age}  # being written: judge by its age
                if not lock_is_stale(doc, self.stale_after_s):
                    beat = doc.get("heartbeat")
                    ago = "" if beat is None else f", heartbeat {_now() - float(beat):.0f} s ago"
                    raise RunDirBusy(
                        f"{self.dir} is in use by another run (host {doc.get('host')}, pid "
                        f"{doc.get('pid')}{ago}, command {doc.get('command')!r}); wait for it "
                        f"to finish or choose another --out (a crashed run's lock is taken over "
                        f"once its pid is gone or its heartbeat is {self.stale_after_s:.0f} s "
                        f"old; {self.path})"
                    )
                print(
                    f"warning: taking over the stale lock of {self.dir} (host {doc.get('host')}, "
                    f"pid {doc.get('pid')})",
                    file=sys.stderr,
                )
                with contextlib.suppress(FileNotFoundError):
                    self.path.unlink()
                continue
            with os.fdopen(fd, "w") as fh:
                fh.write(self._content())
            self._thread = threading.Thread(target=self._beat, name="runlock", daemon=True)
            self._thread.start()
            return self
        raise RunDirBusy(f"{self.dir}: could not take the lock {self.path}")

    def _beat(self) -> None:
        while not self._stop.wait(self.heartbeat_s):
            doc = read_lock(self.path)
            if doc is None or doc.get("token") != self._doc["token"]:
                return  # taken over (we were judged stale) or removed: stop refreshing
            tmp = self.path.with_name(f"{self.path.name}.{os.getpid()}.tmp")
            try:
                tmp.write_text(self._content())
                os.replace(tmp, self.path)
            except OSError:
                pass

    def release(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2 * self.heartbeat_s)
        doc = read_lock(self.path)
        if doc is not None and doc.get("token") == self._doc.get("token"):
            with contextlib.suppress(FileNotFoundError):
                self.path.unlink()

    def __enter__(self) -> RunLock:
        return self.acquire()

    def __exit__(self, *exc: Any) -> None:
        self.release()


def check_out_dir(out: str | Path) -> Path:
    """``out`` as a directory (created): a RunDirError (exit 2) when it is a file or cannot be
    created or written."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise RunDirError(f"--out {out} exists and is not a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RunDirError(f"--out {out}: cannot create the directory ({exc.strerror})") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise RunDirError(f"--out {out}: the directory is not writable")
    return out


@contextlib.contextmanager
def claim(
    out: str | Path,
    *,
    marker: Sequence[str],
    overwrite: bool = False,
    resume: bool = False,
    command: str | None = None,
    what: str = "run",
    clear: Sequence[str] = (),
) -> Iterator[Path]:
    """Own the run directory ``out`` for the ``with`` block. An existing run (any of the
    ``marker`` files present and non-empty) needs ``resume`` (continue it) or ``overwrite``
    (the ``clear`` files are removed first); else RunDirError. Yields the directory."""
    if overwrite and resume:
        raise RunDirError("--overwrite and --resume exclude each other")
    out = check_out_dir(out)
    with RunLock(out, command):
        found = [m for m in marker if (out / m).is_file() and (out / m).stat().st_size > 0]
        if found and not (overwrite or resume):
            raise RunDirError(
                f"{out} already holds a {what} ({', '.join(found)}): pass --resume to continue "
                f"it, --overwrite to replace it, or choose another --out"
            )
        if overwrite:
            for name in clear:
                with contextlib.suppress(FileNotFoundError):
                    (out / name).unlink()
        yield out


def _error_log(out: str | Path | None) -> Path:
    text = traceback.format_exc()
    if out is not None:
        try:
            p = Path(out)
            if p.is_dir():
                log = p / "error.log"
                log.write_text(text)
                return log
        except OSError:
            pass
    fd, name = tempfile.mkstemp(prefix="tractor-gym-error-", suffix=".log")
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    return Path(name)


_USER_OS_ERRORS = (
    FileNotFoundError,
    FileExistsError,
    NotADirectoryError,
    IsADirectoryError,
    PermissionError,
)


def cli(
    prog: str, body: Callable[[], int], out: Callable[[], str | Path | None] | None = None
) -> int:
    """Run a CLI ``body`` with the exit codes of the baselines: its own return (0 ok, 1 failed
    episodes or infeasible), 2 for a ValueError or a missing/unwritable file (one line, no
    traceback), 130 on Ctrl-C, 3 for anything else (one line naming the file, ``OUT/error.log``
    or a temp file, that holds the traceback)."""
    try:
        return int(body())
    except (ValueError, *_USER_OS_ERRORS) as exc:
        msg = str(exc) if isinstance(exc, ValueError) else f"{exc.strerror or exc}: {exc.filename}"
        print(f"{prog}: error: {msg}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # the one place that turns crashes into exit 3
        log = _error_log(out() if out is not None else None)
        print(
            f"{prog}: internal error: {type(exc).__name__}: {exc} (traceback in {log})",
            file=sys.stderr,
        )
        return EXIT_INTERNAL
