"""Run directories owned by one runner at a time, and the exit codes of the baselines CLIs
(floor 7).

A command that writes a run directory (``leaderboard``, ``merge``, ``tune``, ``train_ppo``,
``reproduce_paper``, ``ppo_report``) holds :class:`RunLock` on it: ``OUT/.lock``, a JSON file
naming the host, the PID, the command and the runner's ``token``, created complete and at once
(``os.link`` of a written temp file: exclusive where link(2) is atomic, as locally and on NFS;
tested on one host) and never rewritten. Its
*heartbeat* is the file's modification time, refreshed every :data:`HEARTBEAT_S` seconds with
``os.utime`` by a daemon thread (touching never replaces the file, so a runner that lost the
lock cannot overwrite its successor's).

A lock is stale when its PID is gone in this process space (host name, boot and PID namespace:
:func:`process_space`), or its heartbeat is more than
:data:`STALE_AFTER_S` seconds old *or* more than that ahead of this host's clock (no live runner
writes a heartbeat from the future; clock skew up to the timeout is tolerated). Taking a stale
lock over, and releasing one's own, first claims the lock's generation: ``OUT/.lock.claim-<hash
of its token>``, created exclusively, so that exactly one of any number of simultaneous takers
wins; the winner checks that the lock still holds that token, removes it and creates its own
(exclusively again: a fresh runner that came in between wins instead). A claim older than
:data:`STALE_AFTER_S` (a taker that crashed in the middle) is broken by an atomic rename.

A runner checks that it still owns the lock before every write (:meth:`RunLock.check`,
:func:`check_owner`); one that lost it (stopped for longer than the timeout, e.g. SIGSTOP, a
laptop lid, a preempted node) stops with :class:`LockLost` and writes nothing more. A second
runner fails at once with :class:`RunDirBusy`.

A ``--jobs 1`` run forks its one worker while the heartbeat thread runs: each beat (reading the
lock file, ``os.utime``) holds ``_BEAT_GUARD``, and an ``os.register_at_fork`` hook takes it
before every fork, so a child is never forked in the middle of a beat, while that thread holds a
lock (an open file object's, the C library's) that the thread, absent in the child, would never
release. The hook blocks every fork of the process while a beat runs: a beat stuck on hung
storage (e.g. a dead network mount) blocks forks too, until it returns.

"""

from __future__ import annotations

import contextlib
import datetime as _dt
import hashlib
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
    "LockLost",
    "RunDirBusy",
    "RunDirError",
    "RunLock",
    "check_out_dir",
    "check_owner",
    "claim",
    "cli",
    "lock_is_stale",
    "read_lock",
]

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERNAL = 0, 1, 2, 3

#: held by the heartbeat thread for each beat, and by a forking thread across the fork
_BEAT_GUARD = threading.Lock()
os.register_at_fork(
    before=_BEAT_GUARD.acquire,
    after_in_parent=_BEAT_GUARD.release,
    after_in_child=_BEAT_GUARD.release,  # the child's copy was taken by its only thread
)
LOCK_NAME = ".lock"
#: Seconds after which a lock without a heartbeat is stale (``TRACTOR_GYM_LOCK_STALE_S`` overrides
#: it, e.g. longer for shared storage whose clocks drift, shorter for tests); the heartbeat
#: comes every 5 s, or a quarter of that when it is shorter.
def _stale_after_s() -> float:
    raw = os.environ.get("TRACTOR_GYM_LOCK_STALE_S", "")
    if not raw:
        return 60.0
    try:
        v = float(raw)
    except ValueError:
        v = -1.0
    if not (0.5 <= v < 1e7):
        print(f"warning: TRACTOR_GYM_LOCK_STALE_S={raw!r} is not seconds in [0.5, 1e7): using 60",
              file=sys.stderr)  # fmt: skip
        return 60.0
    return v


STALE_AFTER_S = _stale_after_s()
HEARTBEAT_S = min(5.0, STALE_AFTER_S / 4)


class RunDirError(ValueError):
    """A run directory cannot be used as asked (exists without --overwrite/--resume, not a
    directory, a resume with different settings): a user error, exit 2."""


class RunDirBusy(RunDirError):
    """Another live runner owns the run directory."""


class LockLost(RunDirBusy):
    """This runner no longer owns its run directory: another runner took the lock over (this
    one was judged stale). Nothing more may be written."""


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
    """The lock file's content with ``heartbeat`` set to its modification time (None: no lock;
    ``{"heartbeat": mtime}`` only: unreadable or not a lock written by :class:`RunLock`)."""
    # One open file for both: a stat of the path and a read of it could see two generations of
    # the lock (a taker replacing it in between), pairing the new token with the old heartbeat.
    try:
        with open(path, "rb") as f:
            beat = os.fstat(f.fileno()).st_mtime
            raw = f.read(65_537)
    except FileNotFoundError:
        return None
    except OSError:
        return {}
    try:
        doc = json.loads(raw) if len(raw) <= 65_536 else {}
    except (json.JSONDecodeError, UnicodeDecodeError):
        doc = {}
    doc = doc if isinstance(doc, dict) else {}
    doc["heartbeat"] = beat
    return doc


def process_space() -> str:
    """Where a PID means one process: this boot of this kernel and this PID namespace. Two
    containers may share a host name (and a volume) but not a PID namespace; a PID test across
    them would judge a live runner dead."""
    parts = []
    for path, read in (
        ("/proc/sys/kernel/random/boot_id", lambda p: Path(p).read_text().strip()),
        ("/proc/self/ns/pid", lambda p: str(os.stat(p).st_ino)),
    ):
        try:
            parts.append(read(path))
        except OSError:
            parts.append("?")
    return ":".join(parts)


def lock_is_stale(doc: dict[str, Any], stale_after_s: float = STALE_AFTER_S) -> bool:
    """True when the lock's owner is gone: its PID is not alive in this process space (same
    host name, boot and PID namespace: :func:`process_space`), or its heartbeat is more than
    ``stale_after_s`` old or ahead of this clock (any host)."""
    same_space = doc.get("host") == socket.gethostname() and doc.get("space") == process_space()
    if same_space and isinstance(doc.get("pid"), int):
        if not _pid_alive(doc["pid"]):
            return True
    beat = doc.get("heartbeat")
    if isinstance(beat, bool) or not isinstance(beat, (int, float)):
        return True
    return abs(_now() - float(beat)) > stale_after_s


def _create_exclusive(path: Path, text: str) -> bool:
    """Create ``path`` holding ``text`` unless it exists: written to a temp file, then
    hard-linked (atomic and exclusive, also on NFS, where a lost reply is checked through the
    link count). True when this call created it."""
    tmp = path.with_name(f"{path.name}.{socket.gethostname()}.{os.getpid()}.{time.monotonic_ns()}")
    tmp.write_text(text)
    try:
        os.link(tmp, path)
        return True
    except FileExistsError:
        return False
    except OSError:
        return os.stat(tmp).st_nlink == 2
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


_HELD: dict[Path, RunLock] = {}  # this process's locks by directory (for check_owner)


def check_owner(directory: str | Path) -> None:
    """Before a write into ``directory``: :class:`LockLost` when this process held its lock and
    lost it to another runner (nothing when it holds no lock there)."""
    lock = _HELD.get(Path(directory).resolve())
    if lock is not None:
        lock.check()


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
        self._lost = threading.Event()
        self._thread: threading.Thread | None = None
        self._doc: dict[str, Any] = {}
        self.token = ""

    def claim_path(self, token: str) -> Path:
        """The claim file of the lock generation ``token``."""
        digest = hashlib.sha256(str(token).encode()).hexdigest()[:16]
        return self.path.with_name(f"{self.path.name}.claim-{digest}")

    def _claim(self, token: str) -> Path | None:
        """Claim the generation ``token`` of the lock (exclusive); a claim left for longer than
        the timeout by a crashed taker is broken (rename: one breaker wins). None: another
        runner holds the claim."""
        claim = self.claim_path(token)
        if _create_exclusive(claim, self.token + "\n"):
            return claim
        try:
            age = _now() - os.stat(claim).st_mtime
        except FileNotFoundError:
            return self._claim(token) if _create_exclusive(claim, self.token + "\n") else None
        if abs(age) <= self.stale_after_s:
            return None
        broken = claim.with_name(f"{claim.name}.broken-{os.getpid()}-{time.monotonic_ns()}")
        try:
            os.rename(claim, broken)  # atomic: of several breakers one succeeds
        except FileNotFoundError:
            return None
        if abs(_now() - os.stat(broken).st_mtime) <= self.stale_after_s:
            # another breaker renewed the claim between our look and our rename: give it back
            with contextlib.suppress(OSError):
                os.link(broken, claim)
            broken.unlink()
            return None
        broken.unlink()
        return claim if _create_exclusive(claim, self.token + "\n") else None

    def acquire(self) -> RunLock:
        host, pid = socket.gethostname(), os.getpid()
        self.token = f"{host}:{pid}:{time.time_ns()}:{os.urandom(4).hex()}"
        self._doc = {
            "host": host,
            "space": process_space(),
            "pid": pid,
            "command": self.command,
            "started": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
            "token": self.token,
        }
        text = json.dumps(self._doc, indent=2) + "\n"
        for _ in range(5):
            if _create_exclusive(self.path, text):
                return self._start()
            doc = read_lock(self.path)
            if doc is None:
                continue  # released meanwhile
            if not lock_is_stale(doc, self.stale_after_s):
                raise self._busy(doc)
            old = str(doc.get("token", ""))
            claim = self._claim(old)
            if claim is None:  # another runner is taking it over right now
                raise self._busy(doc, taking_over=True)
            try:
                now = read_lock(self.path)
                if now is not None and str(now.get("token", "")) == old:
                    print(
                        f"warning: taking over the stale lock of {self.dir} (host "
                        f"{doc.get('host')}, pid {doc.get('pid')}, heartbeat "
                        f"{_now() - float(doc['heartbeat']):.0f} s ago)",
                        file=sys.stderr,
                    )
                    with contextlib.suppress(FileNotFoundError):
                        self.path.unlink()
                if _create_exclusive(self.path, text):
                    return self._start()
            finally:
                with contextlib.suppress(FileNotFoundError):
                    claim.unlink()
        raise RunDirBusy(f"{self.dir}: could not take the lock {self.path}")

    def _busy(self, doc: dict[str, Any], taking_over: bool = False) -> RunDirBusy:
        beat = doc.get("heartbeat")
        ago = "" if beat is None else f", heartbeat {_now() - float(beat):.0f} s ago"
        what = "being taken over by another runner" if taking_over else "in use by another run"
        return RunDirBusy(
            f"{self.dir} is {what} (host {doc.get('host')}, pid {doc.get('pid')}{ago}, "
            f"command {doc.get('command')!r}); wait for it to finish or choose another --out "
            f"(a crashed run's lock is taken over once its pid is gone or its heartbeat is "
            f"{self.stale_after_s:.0f} s old; {self.path})"
        )

    def _start(self) -> RunLock:
        self._stop.clear()
        self._lost.clear()
        _HELD[self.dir.resolve()] = self
        self._thread = threading.Thread(target=self._beat, name="runlock", daemon=True)
        self._thread.start()
        return self

    def owns(self) -> bool:
        """Whether the lock file still holds this runner's token and no one claims it."""
        doc = read_lock(self.path)
        return (
            doc is not None
            and doc.get("token") == self.token
            and not self.claim_path(self.token).exists()
        )

    def check(self) -> None:
        """:class:`LockLost` (with who holds the lock now) unless this runner still owns it."""
        if not self._lost.is_set() and self.owns():
            return
        self._lost.set()
        doc = read_lock(self.path) or {}
        raise LockLost(
            f"{self.dir}: this runner lost its lock to another runner (host {doc.get('host')}, "
            f"pid {doc.get('pid')}, command {doc.get('command')!r}): it was judged stale (no "
            f"heartbeat for {self.stale_after_s:.0f} s, e.g. the process was stopped); stopping "
            "without writing anything more (the records written so far stay; the other runner "
            "continues the run)"
        )

    def _beat(self) -> None:
        while not self._stop.wait(self.heartbeat_s):
            with _BEAT_GUARD:  # no fork in the middle of a beat (module docstring)
                if not self.owns():
                    self._lost.set()
                    return  # taken over (we were judged stale) or removed: stop refreshing
                with contextlib.suppress(OSError):
                    os.utime(self.path)

    def release(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2 * self.heartbeat_s)
        if _HELD.get(self.dir.resolve()) is self:
            del _HELD[self.dir.resolve()]
        if not self.token or self._lost.is_set():
            return
        claim = self._claim(self.token)  # a taker holding it owns the lock now: leave it
        if claim is None:
            return
        try:
            doc = read_lock(self.path)
            if doc is not None and doc.get("token") == self.token:
                with contextlib.suppress(FileNotFoundError):
                    self.path.unlink()
        finally:
            with contextlib.suppress(FileNotFoundError):
                claim.unlink()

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
