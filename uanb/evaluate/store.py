"""An append-only JSON-lines store of episode records that survives being killed.

Each batch of records is encoded first and written with a single ``os.write`` on a file
opened with ``O_APPEND``, then ``fsync``-ed, so a record is either entirely in the file or not
at all. If a process dies in the middle of a write, the file ends without a newline; readers
ignore such a trailing fragment and the next writer truncates it before appending, so a
partial record never becomes part of the results.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any


def episode_key(record: Mapping[str, Any]) -> str:
    """What identifies an episode: configuration id, task, seed and method name."""
    return f'{record["config_id"]}|{record["task"]}|{int(record["seed"])}|{record["method"]}'


class EpisodeStore:
    """Records of finished episodes in one ``.jsonl`` file."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)

    def _lines(self) -> Iterator[str]:
        if not self.path.is_file():
            return
        data = self.path.read_bytes()
        complete = data[: data.rfind(b"\n") + 1]  # drop a trailing fragment of a killed write
        for line in complete.decode("utf-8").splitlines():
            if line.strip():
                yield line

    def records(self) -> list[dict[str, Any]]:
        """Every complete record, in the order written; a duplicate key keeps the first."""
        seen: set[str] = set()
        out = []
        for line in self._lines():
            rec = json.loads(line)
            key = episode_key(rec)
            if key not in seen:
                seen.add(key)
                out.append(rec)
        return out

    def keys(self) -> set[str]:
        """Keys of the finished episodes."""
        return {episode_key(json.loads(line)) for line in self._lines()}

    def _truncate_fragment(self) -> None:
        if not self.path.is_file():
            return
        size = self.path.stat().st_size
        if size == 0:
            return
        with open(self.path, "rb+") as fh:
            fh.seek(-1, os.SEEK_END)
            if fh.read(1) == b"\n":
                return
            data = self.path.read_bytes()
            fh.truncate(data.rfind(b"\n") + 1)
            fh.flush()
            os.fsync(fh.fileno())

    def append(self, records: Iterable[Mapping[str, Any]]) -> int:
        """Append records atomically (one write, then fsync); returns how many."""
        payload = "".join(json.dumps(r, sort_keys=True, allow_nan=False) + "\n" for r in records)
        if not payload:
            return 0
        self._truncate_fragment()
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            data = payload.encode("utf-8")
            written = os.write(fd, data)
            while written < len(data):  # os.write may be short for huge payloads
                written += os.write(fd, data[written:])
            os.fsync(fd)
        finally:
            os.close(fd)
        return payload.count("\n")
