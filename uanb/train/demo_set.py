"""Which demonstrations a set holds: the name both the Ravens-style sets (:mod:`uanb.train.demos`)
and the RLBench-style keyframe sets (:mod:`uanb.train.keyframes`) are cached under."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class DemoSet:
    """Which demonstrations: ``count`` successful episodes of ``task`` from seed index ``start``."""

    task: str
    split: str
    count: int
    start: int = 0

    @property
    def stem(self) -> str:
        return f"{self.task}--{self.split}-{self.start}-{self.count}"
