"""Create the kit's virtual environment (``python -m uanb bootstrap``).

Standard library only: this module runs under a bare Python before anything is installed.
It creates ``.venv`` next to ``pyproject.toml`` when missing, installs the exact pins from
``environment.txt``, installs the kit itself in editable mode, and writes a stamp so that a
second call with unchanged pins returns at once.
"""

from __future__ import annotations

import hashlib
import subprocess
import sys
from pathlib import Path

EXPECTED_PYTHON = (3, 11)
STAMP_NAME = ".uanb-bootstrap"
HASHED_FILES = ("environment.txt", "pyproject.toml")


class BootstrapError(RuntimeError):
    """A bootstrap step failed."""


def repo_root() -> Path:
    """The directory holding ``pyproject.toml`` above this file."""
    here = Path(__file__).resolve().parent
    for candidate in (here, *here.parents):
        if (candidate / "pyproject.toml").is_file():
            return candidate
    raise FileNotFoundError(f"no pyproject.toml found above {here}")


def venv_dir(root: Path | None = None) -> Path:
    """The kit's virtual environment directory (``<repo>/.venv``)."""
    return (root or repo_root()) / ".venv"


def venv_python(root: Path | None = None) -> Path:
    """Path of the Python interpreter inside the kit's virtual environment."""
    venv = venv_dir(root)
    if sys.platform == "win32":
        return venv / "Scripts" / "python.exe"
    return venv / "bin" / "python"


def requirements_hash(root: Path | None = None) -> str:
    """sha256 over ``environment.txt`` and ``pyproject.toml`` (in that order)."""
    root = root or repo_root()
    digest = hashlib.sha256()
    for name in HASHED_FILES:
        digest.update(name.encode() + b"\0")
        digest.update((root / name).read_bytes())
        digest.update(b"\0")
    return digest.hexdigest()


def _run_step(description: str, command: list[str], cwd: Path) -> None:
    print(f"uanb bootstrap: {description}", flush=True)
    print("  $ " + " ".join(command), flush=True)
    try:
        result = subprocess.run(command, cwd=cwd, check=False)
    except OSError as exc:
        raise BootstrapError(f"step '{description}' could not start: {exc}") from exc
    if result.returncode != 0:
        raise BootstrapError(f"step '{description}' failed with exit code {result.returncode}")


def _warn_if_unexpected_python() -> None:
    if sys.version_info[:2] != EXPECTED_PYTHON:
        print(
            f"uanb bootstrap: WARNING: creating .venv with Python {sys.version_info.major}."
            f"{sys.version_info.minor} ({sys.executable}), but environment.txt is pinned for "
            f"Python {EXPECTED_PYTHON[0]}.{EXPECTED_PYTHON[1]}; some pins may not install. "
            "Run it with python3.11 if you can.",
            file=sys.stderr,
            flush=True,
        )


def bootstrap(root: Path | None = None) -> None:
    """Create/refresh ``.venv``; a fast no-op when the stamp matches the pins."""
    root = root or repo_root()
    python = venv_python(root)
    stamp = venv_dir(root) / STAMP_NAME
    wanted = requirements_hash(root)
    if python.exists() and stamp.is_file() and stamp.read_text().strip() == wanted:
        print(f"uanb bootstrap: {venv_dir(root)} is up to date (stamp {wanted[:12]}).")
        return

    if not python.exists():
        _warn_if_unexpected_python()
        _run_step(
            f"create virtual environment {venv_dir(root)}",
            [sys.executable, "-m", "venv", str(venv_dir(root))],
            root,
        )
    _run_step(
        "install pinned dependencies from environment.txt",
        [str(python), "-m", "pip", "install", "-r", "environment.txt"],
        root,
    )
    _run_step(
        "install uanb in editable mode",
        [str(python), "-m", "pip", "install", "--no-deps", "--no-build-isolation", "-e", "."],
        root,
    )
    stamp.write_text(wanted + "\n")
    print(f"uanb bootstrap: done; use {python}")


def main(argv: list[str] | None = None) -> int:
    """Entry point for ``python -m uanb bootstrap``; returns the exit code."""
    del argv
    try:
        bootstrap()
    except (BootstrapError, OSError) as exc:
        print(f"uanb bootstrap: FAILED: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
