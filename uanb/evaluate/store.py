"""An append-only JSON-lines store of episode records that loses no complete record.

One JSON object per line (UTF-8, sorted keys), each with the key fields ``config_id``, ``task``,
``seed`` and ``method``. What the store guarantees:

- **Atomic, validated appends.** A batch is validated and encoded before anything is written
  (a bad record writes nothing), then written with one ``os.write`` on ``O_APPEND`` and
  ``fsync``-ed, under the store's lock file ``<store>.lock``. A writer killed mid-write leaves
  at most an unterminated fragment at the end of the file.
- **A complete record is never removed.** An unterminated last line that parses as a record is
  a record: readers return it and the next writer adds its newline. Only a fragment that does
  not parse is taken out, and it is moved, not deleted (below).
- **Bad lines are reported and quarantined.** A line that is not a record (not UTF-8, not
  JSON, not an object, or without valid key fields) is reported as a ``path:line`` warning and
  skipped by readers; the next writer moves it, with its line number and exact bytes, to
  ``<store>.quarantine`` and rewrites the store without it (temporary file, ``fsync``, rename:
  a kill leaves the old file or the new one).
- **No duplicates.** ``append`` skips records whose key is already stored, re-checked under
  the lock, and :meth:`EpisodeStore.exclusive` lets an evaluation hold the lock for a whole run
  (a second run on the same store fails at once, naming the first one's pid).

Readers take no lock. Every writer must go through :class:`EpisodeStore`.
"""

from __future__ import annotations

import base64
import hashlib
import json
import os
import shutil
import threading
import time
import warnings
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from ..lockfile import LockBusyError, LockFile, describe_holder

KEY_FIELDS = ("config_id", "task", "seed", "method")


class StoreWarning(UserWarning):
    """A line of an episode store that is not a record (reported with ``path:line``)."""


class StoreBusyError(LockBusyError):
    """Another process holds the store's lock (an evaluation running on the same store)."""


def episode_key(record: Mapping[str, Any]) -> str:
    """What identifies an episode: configuration id, task, seed and method name."""
    return f'{record["config_id"]}|{record["task"]}|{int(record["seed"])}|{record["method"]}'


def record_problem(record: object) -> str | None:
    """Why ``record`` is not a storable episode record, or None when it is one."""
    if not isinstance(record, Mapping):
        return f"a {type(record).__name__}, not a mapping"
    missing = [f for f in KEY_FIELDS if f not in record]
    if missing:
        return f"missing key field(s) {', '.join(missing)}"
    for name in ("config_id", "task", "method"):
        if not isinstance(record[name], str):
            return f"{name} is {record[name]!r}, not a string"
    seed = record["seed"]
    if not isinstance(seed, int) or isinstance(seed, bool):
        return f"seed is {seed!r}, not an integer"
    return None


def encode_record(record: Mapping[str, Any]) -> bytes:
    """The store line of ``record`` (sorted-key JSON, newline); TypeError/ValueError say why not."""
    problem = record_problem(record)
    if problem is not None:
        raise (ValueError if isinstance(record, Mapping) else TypeError)(problem)
    try:
        text = json.dumps(dict(record), sort_keys=True, allow_nan=False)
    except ValueError as exc:
        raise ValueError(f"{episode_key(record)}: numbers must be finite ({exc})") from exc
    except TypeError as exc:
        raise TypeError(f"{episode_key(record)} is not JSON-serialisable ({exc})") from exc
    return text.encode("utf-8") + b"\n"


def parse_line(raw: bytes) -> tuple[dict[str, Any] | None, str]:
    """(record, "") for a record line, (None, why) for a bad one, (None, "") for a blank one."""
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        return None, f"not UTF-8 (byte {exc.start}: {exc.reason})"
    if not text.strip():
        return None, ""
    try:
        obj = json.loads(text)
    except ValueError as exc:
        return None, f"not JSON ({getattr(exc, 'msg', exc)} at column {getattr(exc, 'colno', '?')})"
    problem = record_problem(obj)
    if problem is not None:
        return None, f"not an episode record ({problem})"
    return obj, ""


@dataclass(frozen=True)
class Line:
    """One line of a store file: where it is, its bytes, and the record or why it is none."""

    no: int  # 1-based line number
    offset: int  # byte offset of its first byte
    raw: bytes  # its bytes, without the newline
    terminated: bool  # False for an unterminated end of the file (a killed or in-flight write)
    record: dict[str, Any] | None
    reason: str  # why it is not a record; "" for records and blank lines

    @property
    def end(self) -> int:
        return self.offset + len(self.raw) + self.terminated


def scan(fh: IO[bytes], offset: int = 0, line: int = 0) -> Iterator[Line]:
    """Every line of ``fh`` from byte ``offset`` (the start of line ``line + 1``), parsed."""
    fh.seek(offset)
    for raw in fh:
        line += 1
        terminated = raw.endswith(b"\n")
        body = raw[:-1] if terminated else raw
        rec, reason = parse_line(body)
        yield Line(line, offset, body, terminated, rec, reason)
        offset += len(raw)


@dataclass
class _Index:
    """What one reader knows of the file: keys of its complete lines up to ``offset``."""

    ident: tuple[int, int] | None = None  # (st_dev, st_ino) of the file scanned
    offset: int = 0  # bytes scanned: always just after a newline
    lines: int = 0  # lines scanned
    keys: set[str] = field(default_factory=set)
    bad: list[Line] = field(default_factory=list)  # complete lines that are not records
    tail: Line | None = None  # the unterminated last line, when there is one


class EpisodeStore:
    """Records of finished episodes in one ``.jsonl`` file (see the module's guarantees).

    ``lock_timeout``: seconds an ``append`` waits for another process's lock before raising
    :class:`StoreBusyError`.
    """

    def __init__(self, path: str | os.PathLike[str], *, lock_timeout: float = 60.0) -> None:
        self.path = Path(path)
        self.lock_timeout = float(lock_timeout)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError:
            pass  # reported by check_writable, before anything is run
        self._lock = LockFile(self.lock_path, what="the lock of episode store")
        self._mutex = threading.RLock()
        self._index = _Index()

    def __repr__(self) -> str:
        return f"EpisodeStore({str(self.path)!r})"

    def __reduce__(self):
        return (_rebuild, (str(self.path), self.lock_timeout))

    @property
    def lock_path(self) -> Path:
        return self.path.with_name(self.path.name + ".lock")

    @property
    def quarantine_path(self) -> Path:
        return self.path.with_name(self.path.name + ".quarantine")

    # -- reading (no lock) --------------------------------------------------------------------

    def records(self) -> list[dict[str, Any]]:
        """Every stored record, in the order written; a duplicate key keeps the first.

        Bad lines are skipped with a :class:`StoreWarning` naming ``path:line``; an
        unterminated last line counts when it parses as a record.
        """
        seen: set[str] = set()
        out = []
        with self._open_for_reading() as fh:
            if fh is None:
                return out
            for line in scan(fh):
                if line.record is not None:
                    key = episode_key(line.record)
                    if key not in seen:
                        seen.add(key)
                        out.append(line.record)
                elif line.reason and line.terminated:
                    self._warn(line, "skipped (the next append moves it to the quarantine file)")
        return out

    def keys(self) -> set[str]:
        """Keys of the stored records (read incrementally: a second call reads only new lines)."""
        with self._mutex:
            self._refresh()
            return set(self._index.keys)

    # -- writing -------------------------------------------------------------------------------

    def check_writable(self) -> None:
        """Raise a clear error naming the path unless records can be appended to this store.

        Creates the store's directory and an empty store file when they are missing; a
        directory, a file without write permission bits, or an unwritable location is refused.
        """
        p = self.path
        if p.is_dir():
            raise IsADirectoryError(f"episode store {p} is a directory; give a file path such as "
                                    f"{p / 'episodes.jsonl'}")
        try:
            p.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise PermissionError(f"cannot create the directory of episode store {p}: {exc}") from exc
        if p.exists() and not p.stat().st_mode & 0o222:
            raise PermissionError(f"episode store {p} is read-only (mode {oct(p.stat().st_mode & 0o777)}); "
                                  "make it writable (chmod u+w) or give another path")
        existed = p.exists()
        try:
            os.close(os.open(p, os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_CLOEXEC, 0o644))
        except OSError as exc:
            raise PermissionError(f"episode store {p} is not writable: {exc.strerror}") from exc
        if not existed:
            _fsync_dir(p.parent)
        if not os.access(p.parent, os.W_OK):
            raise PermissionError(f"the directory of episode store {p} is not writable (its lock file "
                                  "and repairs are written there)")

    @contextmanager
    def exclusive(self, timeout: float = 0.0) -> Iterator["EpisodeStore"]:
        """Hold the store's lock for the block: checked writable, repaired, no other writer.

        Raises :class:`StoreBusyError` (naming the holder's pid) when another process holds
        it for more than ``timeout`` seconds. Appends inside the block reuse the lock.
        """
        self.check_writable()
        with self._held(timeout):
            with self._mutex:
                self._repair_locked()
            yield self

    def append(self, records: Iterable[Mapping[str, Any]]) -> int:
        """Append the records whose key is not yet stored: one write, then fsync; returns how many.

        Every record is validated first (a mapping with string ``config_id``, ``task`` and
        ``method``, an integer ``seed``, JSON-serialisable with finite numbers); if one is not,
        TypeError or ValueError names it and nothing is written.
        """
        batch = self._encode(records)
        if not batch:
            return 0
        with self._held(self.lock_timeout), self._mutex:
            self._repair_locked()
            idx = self._index
            new_keys: list[str] = []
            lines: list[bytes] = []
            for key, line in batch:
                if key not in idx.keys and key not in new_keys:
                    new_keys.append(key)
                    lines.append(line)
            if lines:
                self._write(b"".join(lines), new_keys)
            return len(lines)

    # -- internals -----------------------------------------------------------------------------

    def _encode(self, records: Iterable[Mapping[str, Any]]) -> list[tuple[str, bytes]]:
        if isinstance(records, (Mapping, str, bytes, bytearray)) or not isinstance(records, Iterable):
            raise TypeError(f"{self.path}: append takes an iterable of records (e.g. a list of dicts), "
                            f"got a {type(records).__name__}; wrap a single record in a list")
        out = []
        for i, rec in enumerate(records):
            try:
                line = encode_record(rec)
            except (TypeError, ValueError) as exc:
                raise type(exc)(f"{self.path}: record {i}: {exc}; nothing was appended") from None
            out.append((episode_key(rec), line))
        return out

    @contextmanager
    def _held(self, timeout: float | None) -> Iterator[None]:
        try:
            self._lock.acquire(timeout)
        except LockBusyError as exc:
            raise StoreBusyError(
                f"episode store {self.path} is in use by {describe_holder(exc.holder)} (lock file "
                f"{self.lock_path}); wait for that run to finish or write to another store",
                exc.holder) from None
        try:
            yield
        finally:
            self._lock.release()

    @contextmanager
    def _open_for_reading(self) -> Iterator[IO[bytes] | None]:
        try:
            fh = open(self.path, "rb")
        except FileNotFoundError:
            yield None
            return
        except IsADirectoryError:
            raise IsADirectoryError(f"episode store {self.path} is a directory; give a file path") from None
        with fh:
            yield fh

    def _refresh(self, report: bool = True) -> None:
        """Bring the index up to the end of the file (rescanning if the file was replaced)."""
        with self._open_for_reading() as fh:
            if fh is None:
                self._index = _Index()
                return
            st = os.fstat(fh.fileno())
            ident = (st.st_dev, st.st_ino)
            idx = self._index
            if idx.ident != ident or st.st_size < idx.offset:
                idx = self._index = _Index(ident=ident)
            idx.tail = None
            for line in scan(fh, idx.offset, idx.lines):
                if line.record is not None:
                    idx.keys.add(episode_key(line.record))
                if not line.terminated:
                    idx.tail = line  # not consumed: read again once its newline is there
                    break
                if line.reason:
                    idx.bad.append(line)
                    if report:
                        self._warn(line, "skipped (the next append moves it to the quarantine file)")
                idx.offset, idx.lines = line.end, line.no

    def _repair_locked(self) -> None:
        """With the lock held: quarantine bad lines and a dead fragment, terminate a last record."""
        self._refresh(report=False)
        idx = self._index
        if idx.bad:
            self._quarantine(idx.bad)
            self._rewrite_without(idx.bad)
            self._index = _Index()
            self._refresh()
            idx = self._index
        if idx.tail is None:
            return
        if idx.tail.record is not None or not idx.tail.reason:
            with open(self.path, "ab") as fh:  # the last record only lacks its newline
                fh.write(b"\n")
                fh.flush()
                os.fsync(fh.fileno())
        else:
            self._quarantine([idx.tail])
            with open(self.path, "rb+") as fh:
                fh.truncate(idx.tail.offset)
                fh.flush()
                os.fsync(fh.fileno())
        self._refresh()

    def _write(self, payload: bytes, new_keys: list[str]) -> None:
        idx = self._index
        try:
            fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            raise PermissionError(f"episode store {self.path} is not writable: {exc.strerror}") from exc
        try:
            st = os.fstat(fd)
            before, ident = st.st_size, (st.st_dev, st.st_ino)
            view = memoryview(payload)
            while view:  # os.write may be short for huge payloads
                view = view[os.write(fd, view):]
            os.fsync(fd)
        except BaseException:
            self._index = _Index()  # a failed write may have left a fragment: rescan next time
            raise
        finally:
            os.close(fd)
        if idx.ident is None:
            _fsync_dir(self.path.parent)
        if idx.ident in (None, ident) and before == idx.offset and idx.tail is None:
            idx.ident, idx.offset = ident, before + len(payload)
            idx.lines += payload.count(b"\n")
            idx.keys.update(new_keys)
        else:
            self._index = _Index()

    def _quarantine(self, bad: list[Line]) -> None:
        qpath = self.quarantine_path
        have = set()
        if qpath.is_file():
            for raw in qpath.read_bytes().splitlines():
                try:
                    e = json.loads(raw)
                    have.add((e["line"], e["offset"], e["sha256"]))
                except (ValueError, KeyError, TypeError):
                    continue
        entries = []
        for b in bad:
            sha = hashlib.sha256(b.raw).hexdigest()
            if (b.no, b.offset, sha) not in have:
                entries.append(json.dumps({
                    "store": str(self.path), "line": b.no, "offset": b.offset, "reason": b.reason,
                    "terminated": b.terminated, "sha256": sha, "bytes_b64": base64.b64encode(b.raw).decode(),
                    "text": b.raw[:2000].decode("utf-8", "replace"),
                    "moved_at": time.strftime("%Y-%m-%dT%H:%M:%S%z")}, sort_keys=True) + "\n")
        if entries:
            with open(qpath, "ab") as fh:
                fh.write("".join(entries).encode())
                fh.flush()
                os.fsync(fh.fileno())
        for b in bad:
            self._warn(b, f"moved to {qpath}")

    def _rewrite_without(self, bad: list[Line]) -> None:
        drop = {b.offset for b in bad}
        target = Path(os.path.realpath(self.path))
        tmp = target.with_name(f".{target.name}.rewrite")
        with open(target, "rb") as src, open(tmp, "wb") as dst:
            offset = 0
            for raw in src:
                if offset not in drop:
                    dst.write(raw)
                offset += len(raw)
            dst.flush()
            os.fsync(dst.fileno())
        shutil.copymode(target, tmp)
        os.replace(tmp, target)
        _fsync_dir(target.parent)

    def _warn(self, bad: Line, action: str) -> None:
        what = bad.reason if bad.terminated else f"unterminated last line of a killed write, {bad.reason}"
        warnings.warn(f"{self.path}:{bad.no}: {what}; {action}", StoreWarning, stacklevel=3)


def _rebuild(path: str, lock_timeout: float) -> EpisodeStore:
    return EpisodeStore(path, lock_timeout=lock_timeout)


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


__all__ = ["EpisodeStore", "KEY_FIELDS", "Line", "StoreBusyError", "StoreWarning", "encode_record",
           "episode_key", "parse_line", "record_problem", "scan"]
