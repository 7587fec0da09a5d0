"""The paper's reported numbers: one source of truth for every table that shows them beside ours.

Values are mean ± standard error as printed in the paper (Tables I and II). Table I reports
success rates for PerAct and RVT (18 RLBench tasks, 100 test episodes each) and mean reward for
CLIPort; Table II reports CLIPort's mean reward per task over 1000 test episodes.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Reported:
    """A number from the paper: mean and its standard error."""

    mean: float
    se: float
    #: the decimals the paper prints (Table I three, Table II four: "0.8090 ± 0.0104"); None: the
    #: shortest form (four significant digits, the SE to two)
    digits: int | None = None

    def __str__(self) -> str:
        if self.digits is not None:
            return f"{self.mean:.{self.digits}f} ± {self.se:.{self.digits}f}"
        return f"{self.mean:.4g} ± {self.se:.2g}"


TABLE_I: dict[str, dict[str, Reported]] = {
    "PerAct": {"greedy": Reported(0.382, 0.012), "ua_uncalibrated": Reported(0.385, 0.012),
               "ua_calibrated": Reported(0.414, 0.012)},
    "RVT": {"greedy": Reported(0.602, 0.012), "ua_uncalibrated": Reported(0.607, 0.012),
            "ua_calibrated": Reported(0.623, 0.011)},
    "CLIPort": {"greedy": Reported(0.803, 0.005), "ua_uncalibrated": Reported(0.833, 0.005),
                "ua_calibrated": Reported(0.833, 0.005)},
}
"""Table I: overall score per model and method (success rate; CLIPort: mean reward)."""

TABLE_II: dict[str, dict[str, Reported]] = {
    "stack-block-pyramid-seq-seen-colors": {"greedy": Reported(0.9475, 0.0047, 4), "ua": Reported(0.9815, 0.0027, 4)},
    "packing-seen-google-objects-seq": {"greedy": Reported(0.8090, 0.0104, 4), "ua": Reported(0.8275, 0.0100, 4)},
    "packing-seen-google-objects-group": {"greedy": Reported(0.8846, 0.0080, 4), "ua": Reported(0.9108, 0.0072, 4)},
    "assembling-kits-seq-seen-colors": {"greedy": Reported(0.5706, 0.0116, 4), "ua": Reported(0.6134, 0.0115, 4)},
    "stack-block-pyramid-seq-seen-colors-diff-sizes": {"greedy": Reported(0.7963, 0.0073, 4),
                                                       "ua": Reported(0.9711, 0.0031, 4)},
    "assembling-kits-seq-seen-colors-diff-sizes": {"greedy": Reported(0.4832, 0.0028, 4),
                                                   "ua": Reported(0.5544, 0.0030, 4)},
}
"""Table II: CLIPort mean reward per task (the last two rows add small distractors)."""

KIT_TASK_FOR_PAPER_TASK: dict[str, str] = {
    "packing-seen-google-objects-seq": "packing-seen-objects-seq",
    "packing-seen-google-objects-group": "packing-seen-objects-group",
}
"""The kit's stand-ins: procedurally generated named objects replace Google Scanned Objects."""


def paper_task_for(kit_task: str) -> str:
    """The paper's name of the task the kit's ``kit_task`` reproduces (itself if the same)."""
    reverse = {v: k for k, v in KIT_TASK_FOR_PAPER_TASK.items()}
    return reverse.get(kit_task, kit_task)
