"""Run the PerAct-style study in the background, resumably: ``python -m uanb.studies.keyframe.peract_run``.

The stages (validate, export, preregister, test) are :mod:`uanb.studies.keyframe.run`'s; the
committed files are ``figures/paper/05_*`` and the pre-registration
``figures/paper/05_preregistration.json``.
"""

from __future__ import annotations

import os

from .run import main as keyframe_main
from .run import run as keyframe_run


def run(mode: str = "paper", run_dir: str | os.PathLike[str] | None = None, workers: int = 2,
        weights: str | None = None, stage: str = "all", max_hours: float | None = None,
        records_dir: str | os.PathLike[str] | None = None,
        preregistration: str | os.PathLike[str] | None = None) -> None:
    keyframe_run("peract", mode, run_dir, workers, weights, stage, max_hours, records_dir, preregistration)


def main(argv: list[str] | None = None) -> int:
    return keyframe_main("peract", __doc__.splitlines()[0], argv)


if __name__ == "__main__":
    raise SystemExit(main())
