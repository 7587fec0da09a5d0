"""An exclusive, re-entrant inter-process lock on a sidecar file (``fcntl.flock``).

The kernel releases a ``flock`` when its holder exits, however it exits (SIGKILL included), so a
lock is never stale. The holder writes its pid, host and start time into the file, so a process
that cannot get the lock can say who has it. The file is removed on release; a process that
locked a file someone removed meanwhile sees that the path no longer names its file and
retries, so two processes never both believe they hold the lock.
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import socket
import threading
import time
from pathlib import Path


class LockBusyError(RuntimeError):
    """Another process held the lock for longer than we were willing to wait."""

    def __init__(self, message: str, holder: dict) -> None:
        super().__init__(message)
        self.holder = holder


class LockFile:
    """An exclusive lock on ``path`` (``acquire``/``release``), re-entrant per object.

    ``timeout``: seconds to wait for another holder (0: fail at once, None: wait forever).
    Threads sharing one object are serialised; two objects (or processes) exclude each other.
    """

    POLL_S = 0.01

    def __init__(self, path: str | os.PathLike[str], what: str = "the lock") -> None:
        self.path = Path(path)
        self.what = what
        self._fd: int | None = None
        self._depth = 0
        self._mutex = threading.RLock()

    def acquire(self, timeout: float | None = None) -> None:
        """Hold the lock (again, if this object already holds it); LockBusyError after ``timeout``."""
        self._mutex.acquire()
        try:
            if self._depth == 0:
                self._fd = self._lock_fd(timeout)
            self._depth += 1
        except BaseException:
            self._mutex.release()
            raise

    def release(self) -> None:
        """Undo one ``acquire``; the last one removes the file and unlocks it."""
        if self._depth <= 0:
            raise RuntimeError(f"{self.path}: release() without acquire()")
        self._depth -= 1
        try:
            if self._depth == 0 and self._fd is not None:
                fd, self._fd = self._fd, None
                try:
                    os.unlink(self.path)  # while still locked: a waiter then sees a removed file
                except OSError:
                    pass  # a lock file left behind is harmless: waiters check which file they locked
                finally:
                    os.close(fd)  # closing the descriptor drops the flock
        finally:
            self._mutex.release()

    def _lock_fd(self, timeout: float | None) -> int:
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
            except OSError as exc:
                raise PermissionError(f"cannot create the lock file {self.path}: {exc.strerror}") from exc
            try:
                if not self._flock(fd, deadline):
                    holder = _read_holder(fd)
                    raise LockBusyError(f"{self.what} {self.path} is held by {describe_holder(holder)}", holder)
                if _same_file(fd, self.path):
                    _write_holder(fd)
                    return fd
            except BaseException:
                os.close(fd)
                raise
            os.close(fd)  # the file we locked was removed by its previous holder: retry

    def _flock(self, fd: int, deadline: float | None) -> bool:
        if deadline is None:
            fcntl.flock(fd, fcntl.LOCK_EX)
            return True
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                return True
            except OSError as exc:
                if exc.errno not in (errno.EAGAIN, errno.EACCES):
                    raise
            if time.monotonic() >= deadline:
                return False
            time.sleep(self.POLL_S)


def _same_file(fd: int, path: Path) -> bool:
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return False
    own = os.fstat(fd)
    return (st.st_dev, st.st_ino) == (own.st_dev, own.st_ino)


def _write_holder(fd: int) -> None:
    info = {"pid": os.getpid(), "host": socket.gethostname(),
            "since": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    os.ftruncate(fd, 0)
    os.pwrite(fd, (json.dumps(info) + "\n").encode(), 0)


def _read_holder(fd: int) -> dict:
    try:
        return dict(json.loads(os.pread(fd, 4096, 0) or b"{}"))
    except (OSError, ValueError, TypeError):
        return {}


def describe_holder(holder: dict) -> str:
    """Who holds a lock, from the holder record a :class:`LockBusyError` carries."""
    if not holder.get("pid"):
        return "another process (it has not written its pid yet)"
    return f"pid {holder['pid']} on {holder.get('host', '?')} since {holder.get('since', '?')}"
