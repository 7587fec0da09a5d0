"""Atomic, provenance-stamped writing of figures, tables and key numbers.

Every file is written to a temporary name in its final directory, fsynced and moved into
place with :func:`os.replace`, so a crash never leaves a half-written file under the final
name. Each output directory holds a ``provenance.json`` index mapping file name to the
provenance of the run that wrote it and the sha256 of its bytes.

matplotlib is never imported here; :func:`save_figure` only calls ``fig.savefig``.
"""

from __future__ import annotations

import csv
import dataclasses
import datetime as _dt
import enum
import hashlib
import io
import json
import math
import os
import platform
import subprocess
import tempfile
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from uanb import __version__
from uanb.bootstrap import repo_root as _bootstrap_repo_root

INDEX_NAME = "provenance.json"

# Where each output format can carry the provenance JSON inside the file itself.
_METADATA_KEY = {"png": "Description", "pdf": "Subject", "svg": "Description"}


def repo_root() -> Path:
    """The directory holding ``pyproject.toml`` above this file."""
    return _bootstrap_repo_root()


def write_atomic(path: str | os.PathLike[str], data: bytes | str) -> Path:
    """Write ``data`` to ``path`` atomically (temp file, flush, fsync, ``os.replace``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    fd, tmp_name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(payload)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp_name, 0o644)
        os.replace(tmp_name, path)
    except BaseException:
        try:
            os.unlink(tmp_name)
        except FileNotFoundError:
            pass
        raise
    return path


def output_folder(output_dir: str | os.PathLike[str]) -> Path:
    """The folder a notebook writes its outputs to, created when missing; a ValueError naming it
    when it is an existing file (or lies under one)."""
    path = Path(output_dir)
    for part in (path, *path.parents):
        if part.exists() and not part.is_dir():
            raise ValueError(f"output_dir {str(output_dir)!r}: {part} is a file, not a folder; name a folder "
                             "(it is created when missing)")
    path.mkdir(parents=True, exist_ok=True)
    return path


def code_commit(repo_root: str | os.PathLike[str] | None = None) -> str:
    """``git rev-parse HEAD`` (+ ``-dirty`` when anything outside figures/, runs/ and the trained
    weights changed), or ``"unknown"``. Regenerated outputs (figures/), run state (runs/:
    demonstration caches, a training run's resume state) and weights the kit trains
    (``uanb/heads/weights/``, e.g. a continuation's snapshots written while it runs) are not code."""
    try:
        root = Path(repo_root) if repo_root is not None else _bootstrap_repo_root()
        git = ["git", "-C", str(root)]
        head = subprocess.run(git + ["rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=10, check=False)
        if head.returncode != 0 or not head.stdout.strip():
            return "unknown"
        status = subprocess.run(git + ["status", "--porcelain", "--", ".", ":(exclude)figures", ":(exclude)runs",
                                      ":(exclude)uanb/heads/weights"],
                                capture_output=True,
                                text=True, timeout=30, check=False)
        dirty = status.returncode != 0 or bool(status.stdout.strip())
        return head.stdout.strip() + ("-dirty" if dirty else "")
    except Exception:  # git missing, repo missing, timeout, ...
        return "unknown"


def to_jsonable(value: Any) -> Any:
    """Convert numpy scalars/arrays, enums, dataclasses, tuples and paths to JSON types (recursively)."""
    if isinstance(value, enum.Enum):
        return to_jsonable(value.value)
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, Mapping):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return to_jsonable(dataclasses.asdict(value))
    return value


def provenance(mode: str, notebook: str, **details: Any) -> dict[str, Any]:
    """Provenance record: mode, notebook, commit, versions, UTC time, plus ``details``."""
    record: dict[str, Any] = {
        "mode": mode,
        "notebook": notebook,
        "commit": code_commit(),
        "uanb_version": __version__,
        "created_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "python": platform.python_version(),
        "numpy": np.__version__,
    }
    record.update(to_jsonable(details))
    return record


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _read_index(output_dir: Path) -> dict[str, Any]:
    index_path = output_dir / INDEX_NAME
    if not index_path.is_file():
        return {}
    try:
        index = json.loads(index_path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return index if isinstance(index, dict) else {}


def merge_index(output_dir: str | os.PathLike[str], entries: Mapping[str, Any]) -> Path:
    """Merge ``entries`` (file name → record) into ``output_dir/provenance.json`` atomically."""
    output_dir = Path(output_dir)
    index = _read_index(output_dir)
    index.update(entries)
    text = json.dumps(dict(sorted(index.items())), indent=2, sort_keys=False, allow_nan=False)
    return write_atomic(output_dir / INDEX_NAME, text + "\n")


def _write_indexed(output_dir: Path, file_name: str, payload: bytes,
                   provenance: Mapping[str, Any]) -> Path:
    path = write_atomic(output_dir / file_name, payload)
    merge_index(output_dir, {file_name: {"provenance": to_jsonable(dict(provenance)),
                                         "sha256": _sha256(payload)}})
    return path


def _stem(name: str, extensions: Iterable[str]) -> str:
    for ext in extensions:
        if name.lower().endswith("." + ext.lower()):
            return name[: -len(ext) - 1]
    return name


def save_figure(fig: Any, output_dir: str | os.PathLike[str], name: str,
                provenance: Mapping[str, Any], formats: Sequence[str] = ("png",)) -> list[Path]:
    """Save ``fig`` as ``name.<fmt>`` for each format, atomically, provenance embedded."""
    output_dir = Path(output_dir)
    stem = _stem(name, formats)
    prov_json = json.dumps(to_jsonable(dict(provenance)), sort_keys=True)
    written = []
    for fmt in formats:
        metadata = {_METADATA_KEY[fmt]: prov_json} if fmt in _METADATA_KEY else None
        if metadata is not None and fmt in ("pdf", "svg"):
            metadata["Title"] = stem
        buffer = io.BytesIO()
        fig.savefig(buffer, format=fmt, metadata=metadata)
        written.append(_write_indexed(output_dir, f"{stem}.{fmt}", buffer.getvalue(), provenance))
    return written


def _cell(value: Any, float_format: str) -> str:
    if isinstance(value, np.generic):
        value = value.item()
    if value is None:
        return ""
    if isinstance(value, float):
        return float_format.format(value)
    return str(value)


def _markdown(columns: list[str], body: list[list[str]]) -> str:
    def line(cells: list[str]) -> str:
        return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"

    out = [line(columns), "| " + " | ".join("---" for _ in columns) + " |"]
    out += [line(row) for row in body]
    return "\n".join(out) + "\n"


def _csv(columns: list[str], body: list[list[str]]) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    writer.writerows(body)
    return buffer.getvalue()


def latex_escape(text: str) -> str:
    """Escape the LaTeX specials that occur in plain labels: ``_ & % #``."""
    for char in ("_", "&", "%", "#"):
        text = text.replace(char, "\\" + char)
    return text


def _latex(columns: list[str], body: list[list[str]], first_row: Mapping[str, Any]) -> str:
    align = "".join(
        "r" if isinstance(first_row[c], (int, float, np.number)) and not isinstance(
            first_row[c], bool) else "l"
        for c in columns
    )
    out = [f"\\begin{{tabular}}{{{align}}}", "\\hline",
           " & ".join(latex_escape(c) for c in columns) + " \\\\", "\\hline"]
    out += [" & ".join(latex_escape(c) for c in row) + " \\\\" for row in body]
    out += ["\\hline", "\\end{tabular}"]
    return "\n".join(out) + "\n"


def save_table(rows: Sequence[Mapping[str, Any]], output_dir: str | os.PathLike[str], name: str,
               provenance: Mapping[str, Any], formats: Sequence[str] = ("md", "csv", "tex"),
               float_format: str = "{:.3f}") -> list[Path]:
    """Write ``rows`` as Markdown/CSV/LaTeX tables (columns: first row's keys, in order)."""
    if not rows:
        raise ValueError(f"table {name!r} has no rows")
    columns = [str(c) for c in rows[0].keys()]
    body = [[_cell(row.get(c), float_format) for c in rows[0].keys()] for row in rows]
    render = {"md": lambda: _markdown(columns, body), "csv": lambda: _csv(columns, body),
              "tex": lambda: _latex(columns, body, rows[0])}
    unknown = [fmt for fmt in formats if fmt not in render]
    if unknown:
        raise ValueError(f"unknown table format(s) {unknown}; choose from {sorted(render)}")
    stem = _stem(name, formats)
    output_dir = Path(output_dir)
    return [_write_indexed(output_dir, f"{stem}.{fmt}", render[fmt]().encode("utf-8"),
                           provenance) for fmt in formats]


def _check_numbers(value: Any, where: str) -> Any:
    value = to_jsonable(value)
    if isinstance(value, dict):
        return {k: _check_numbers(v, f"{where}.{k}") for k, v in value.items()}
    if isinstance(value, list):
        return [_check_numbers(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, float) and not math.isfinite(value):
        raise ValueError(f"key number {where} is not finite: {value!r}")
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    raise ValueError(f"key number {where} is not JSON-serialisable: {type(value).__name__}")


def save_key_numbers(numbers: Mapping[str, Any], output_dir: str | os.PathLike[str], name: str,
                     provenance: Mapping[str, Any]) -> Path:
    """Write ``name.json`` = {"numbers", "provenance"}; rejects NaN/inf and non-JSON values."""
    clean = {str(k): _check_numbers(v, str(k)) for k, v in numbers.items()}
    document = {"numbers": clean, "provenance": to_jsonable(dict(provenance))}
    try:
        text = json.dumps(document, indent=2, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"key numbers {name!r} are not JSON-serialisable: {exc}") from exc
    return _write_indexed(Path(output_dir), f"{_stem(name, ['json'])}.json",
                          (text + "\n").encode("utf-8"), provenance)


def save_document(document: Mapping[str, Any], output_dir: str | os.PathLike[str], name: str,
                  provenance: Mapping[str, Any]) -> Path:
    """Write ``name.json`` = {**document, "provenance"} (indexed like every output); rejects NaN/inf."""
    body = {**to_jsonable(dict(document)), "provenance": to_jsonable(dict(provenance))}
    try:
        text = json.dumps(body, indent=2, sort_keys=True, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"document {name!r} is not JSON-serialisable: {exc}") from exc
    return _write_indexed(Path(output_dir), f"{_stem(name, ['json'])}.json", (text + "\n").encode("utf-8"), provenance)


def load_key_numbers(output_dir: str | os.PathLike[str], name: str) -> dict[str, Any]:
    """The ``numbers`` mapping stored by :func:`save_key_numbers` in ``name.json``."""
    path = Path(output_dir) / f"{_stem(name, ['json'])}.json"
    return json.loads(path.read_text(encoding="utf-8"))["numbers"]
