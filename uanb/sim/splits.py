"""The episode seeds of every split, defined once and used by every notebook and test.

An episode is named by its integer seed. The ranges are disjoint, so a demonstration used
for training can never be a calibration, validation or test episode:

* ``train`` 0–9 999: pre-training demonstrations;
* ``calibration`` 10 000–10 999: temperature fitting (the paper's few target-task demos);
* ``validation`` 11 000–11 999: choices made before testing, in three disjoint ranges
  (:data:`VALIDATION_RANGES`): checkpoint selection during pre-training 11 000–11 099,
  held-out calibration metrics 11 100–11 499, hyper-parameter sweeps (τ, σ) 11 500–11 999;
* ``development`` 12 000–12 999: the "test" stage of quick and interactive runs (smoke runs and
  teaching, never reported as evidence);
* ``test`` 13 000–19 999: reported numbers only, run after a committed pre-registration;
  nothing is tuned on them.

:func:`reported_split` says which of the last two a reproduction mode draws its test stage from.

The split also sets a task's *mode*, as in Ravens: train seeds build training scenes
(training colours, training kit shapes); every other split builds evaluation scenes (the
``-unseen-colors`` tasks use CLIPort's evaluation colours, the kits use the held-out shapes).
"""

from __future__ import annotations

from .._validate import check_seed

SPLITS: dict[str, range] = {
    "train": range(0, 10_000),
    "calibration": range(10_000, 11_000),
    "validation": range(11_000, 12_000),
    "development": range(12_000, 13_000),
    "test": range(13_000, 20_000),
}

VALIDATION_RANGES: dict[str, range] = {
    "checkpoint": range(11_000, 11_100),  # validation loss during pre-training
    "holdout": range(11_100, 11_500),  # held-out calibration metrics (ECE, NLL)
    "sweep": range(11_500, 12_000),  # τ, σ and other hyper-parameters
}
"""Disjoint uses of the validation split, so no validation seed serves two choices."""

REPORTED_SPLIT: dict[str, str] = {"paper": "test", "quick": "development", "interactive": "development"}
"""The split a reproduction mode draws its test stage from."""


def check_disjoint(splits: dict[str, range] = SPLITS) -> None:
    """Raise ValueError if two splits share a seed."""
    items = sorted(splits.items(), key=lambda kv: kv[1].start)
    for (name_a, a), (name_b, b) in zip(items, items[1:]):
        if a.stop > b.start:
            raise ValueError(f"seed splits {name_a!r} {a} and {name_b!r} {b} overlap")


check_disjoint()
check_disjoint(VALIDATION_RANGES)
if min(r.start for r in VALIDATION_RANGES.values()) != SPLITS["validation"].start or \
        max(r.stop for r in VALIDATION_RANGES.values()) != SPLITS["validation"].stop:
    raise ValueError("VALIDATION_RANGES must tile the validation split")


def reported_split(mode: str) -> str:
    """``"test"`` for paper mode, ``"development"`` for quick and interactive runs."""
    try:
        return REPORTED_SPLIT[mode]
    except KeyError:
        raise ValueError(f"unknown mode {mode!r}; modes: {', '.join(REPORTED_SPLIT)}") from None


def validation_seeds(purpose: str, n: int | None = None, start: int = 0) -> list[int]:
    """``n`` consecutive validation seeds reserved for ``purpose`` (checkpoint, holdout, sweep)."""
    try:
        r = VALIDATION_RANGES[purpose]
    except KeyError:
        raise ValueError(f"unknown validation purpose {purpose!r}; purposes: "
                         f"{', '.join(VALIDATION_RANGES)}") from None
    return _take(r, f"validation ({purpose})", n, start)


def seeds(split: str, n: int | None = None, start: int = 0) -> list[int]:
    """``n`` consecutive seeds of ``split`` from its ``start``-th seed (all of them if n is None)."""
    try:
        r = SPLITS[split]
    except KeyError:
        raise ValueError(f"unknown split {split!r}; splits: {', '.join(SPLITS)}") from None
    return _take(r, split, n, start)


#: the test-split ranges, each of one study (first seed, count): a study's test stage runs only
#: its own range, and every other test seed is reserved
TEST_RANGES: dict[str, tuple[int, int]] = {
    "ravens": (13_000, 1000), "rlbench": (13_000, 100), "peract-exact": (13_100, 100),
    "premise-dial": (14_000, 200), "conformal": (15_000, 200), "tau-rule": (16_000, 100),
}


def seed_range(split: str, first: int, count: int) -> list[int]:
    """The ``count`` consecutive seeds of ``split`` from the seed ``first`` itself (not an index):
    a study's explicit range, e.g. ``seed_range("test", 13_100, 100)``; ValueError when any of
    them lies outside ``split``."""
    try:
        r = SPLITS[split]
    except KeyError:
        raise ValueError(f"unknown split {split!r}; splits: {', '.join(SPLITS)}") from None
    first, count = check_seed(first), int(count)
    if first not in r:
        raise ValueError(f"seed {first} is not a {split} seed ({r.start}-{r.stop - 1})")
    return _take(r, split, count, first - r.start)


def _take(r: range, name: str, n: int | None, start: int) -> list[int]:
    if n is not None and (isinstance(n, bool) or int(n) != n):
        raise TypeError(f"the number of seeds must be an integer, got {n!r}")
    n = len(r) - start if n is None else int(n)
    if start < 0 or n < 0 or start + n > len(r):
        raise ValueError(f"split {name!r} has {len(r)} seeds; asked for {n} from index {start}")
    return list(r[start:start + n])


def split_of(seed: int) -> str:
    """The split that ``seed`` belongs to (ValueError outside every split, TypeError if not an int)."""
    seed = check_seed(seed)
    for name, r in SPLITS.items():
        if seed in r:
            return name
    raise ValueError(f"seed {seed} is in no split; splits: "
                     + ", ".join(f"{k} {v.start}-{v.stop - 1}" for k, v in SPLITS.items()))


def mode_of(seed: int) -> str:
    """``"train"`` for training seeds, ``"test"`` for every other split (Ravens' task mode)."""
    return "train" if split_of(seed) == "train" else "test"


def require_seed(seed: int | None) -> int:
    """The episode seed as an int; None raises, because every episode is named by its seed.

    Only integers (Python or numpy) are seeds: 11000.9, "11000" and True raise TypeError
    instead of running episode 11000 or the training episode 1.
    """
    if seed is None:
        raise ValueError("reset needs an explicit seed: every episode of the kit is named by its seed "
                         "(see uanb.sim.splits.seeds)")
    return check_seed(seed)
