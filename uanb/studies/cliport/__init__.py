"""The CLIPort-style study: its configuration of the pipeline (:mod:`.study`, re-exported here),
its analyses (:mod:`.analysis`), its pre-registration (:mod:`.preregistration`) and its
background runner (``python -m uanb.studies.cliport.run``, :mod:`.run`)."""

from __future__ import annotations

from typing import Any

from . import family as _family
from . import study as _study
from .study import *  # noqa: F401,F403  (the family's configuration, as ``uanb.studies.cliport.X``)
from .study import __all__ as __all__  # noqa: F401


def __getattr__(name: str) -> Any:
    """Every other name of :mod:`.study` and :mod:`.family` (the τ grid, tasks, helpers) as an
    attribute of the package."""
    for module in (_study, _family):
        if hasattr(module, name):
            return getattr(module, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
