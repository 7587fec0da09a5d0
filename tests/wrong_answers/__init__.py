"""Plausible wrong answers to the notebooks' graded exercises, one module per notebook
(``nbNN.py`` defines ``WRONG = {grade_id: [answer source, ...]}``)."""

from __future__ import annotations

import importlib
import pkgutil


def load() -> dict[str, list[str]]:
    """{grade_id: [wrong answer source, ...]} of every module of this package."""
    out: dict[str, list[str]] = {}
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{__name__}.{info.name}")
        for grade_id, answers in module.WRONG.items():
            if grade_id in out:
                raise ValueError(f"{info.name}: wrong answers for {grade_id!r} are defined twice")
            out[grade_id] = list(answers)
    return out
