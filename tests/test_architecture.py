"""The package's layers: every top-level module is placed in import-linter's contract, and the
bootstrap stays standard-library only (it must run under a bare Python)."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import tomllib

ROOT = Path(__file__).resolve().parents[1]


def _layers(container: str = "uanb") -> list[str]:
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    (contract,) = (c for c in config["tool"]["importlinter"]["contracts"]
                   if c["type"] == "layers" and c["containers"] == [container])
    return [name.strip() for layer in contract["layers"] for name in layer.split("|")]


def _modules_and_packages(folder: Path) -> set[str]:
    return {p.stem for p in folder.glob("*.py") if p.stem != "__init__"} | \
        {p.parent.name for p in folder.glob("*/__init__.py")}


def test_every_module_of_the_studies_has_a_layer() -> None:
    placed = _layers("uanb.studies")
    found = _modules_and_packages(ROOT / "uanb" / "studies")
    assert len(placed) == len(set(placed)) and sorted(found ^ set(placed)) == []
    assert {"cliport", "keyframe", "pipeline"} <= found  # a sub-package per family beside the pipeline


def test_every_top_level_module_has_a_layer() -> None:
    modules = {p.stem for p in (ROOT / "uanb").glob("*.py") if p.stem != "__init__"}
    packages = {p.parent.name for p in (ROOT / "uanb").glob("*/__init__.py")}
    placed = _layers()
    assert len(placed) == len(set(placed)), "a module is placed in two layers"
    assert sorted((modules | packages) - set(placed)) == []
    assert sorted(set(placed) - (modules | packages)) == [], "the contract names a module that is gone"


def test_bootstrap_imports_only_the_standard_library() -> None:
    tree = ast.parse((ROOT / "uanb" / "bootstrap.py").read_text(encoding="utf-8"))
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            imported |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, "bootstrap uses a relative import"
            imported.add((node.module or "").split(".")[0])
    imported.discard("__future__")
    assert sorted(imported - set(sys.stdlib_module_names)) == []
