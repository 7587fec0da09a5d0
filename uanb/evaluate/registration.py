"""What lets the engine run test-split seeds: a pre-registration the gate accepted, or an
explicit "unregistered" run whose records never count for a pre-registered table.

:func:`uanb.studies.preregistration.require_preregistered` returns a :class:`Registration` when the
committed file pre-registers the plan; :func:`check_test_seeds` is the engine's side of that gate.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field


class UnregisteredTestSeeds(PermissionError):
    """Test-split seeds asked of the engine without a pre-registration or ``unregistered=True``."""


@dataclass(frozen=True)
class Registration:
    """A committed pre-registration that the gate accepted: its ``path`` and the seeds it
    registers per task (the engine runs no other test seed under it)."""

    path: str
    seeds: Mapping[str, frozenset[int]] = field(default_factory=dict)
    #: the configuration ids of the registered episodes (checkpoint, precision, methods with τ,
    #: temperatures): a run of any other configuration is not covered by it
    config_ids: frozenset[str] = frozenset()

    @classmethod
    def of(cls, path: str, seeds: Mapping[str, Sequence[int]], config_ids: Iterable[str] = ()) -> "Registration":
        return cls(str(path), {t: frozenset(int(s) for s in ss) for t, ss in seeds.items()}, frozenset(config_ids))


def test_seeds(seeds: Sequence[int]) -> list[int]:
    """The seeds of ``seeds`` that lie in the kit's test split (none without the kit's simulator,
    the optional extra that owns the splits: then the seeds are another world's)."""
    try:
        from ..sim.splits import SPLITS
    except ImportError:
        return []
    test = SPLITS["test"]
    return [int(s) for s in seeds if int(s) in test]


def check_test_seeds(tasks: Sequence[str], seeds: Sequence[int], registration: Registration | None,
                     unregistered: bool, config_ids: Iterable[str] = ()) -> None:
    """Refuse test-split ``seeds`` unless ``registration`` registers every (task, seed) of them
    and every configuration id of the run (``config_ids``), or ``unregistered`` says the run is
    exploratory (its records are marked and keyed apart)."""
    test = test_seeds(seeds)
    if not test:
        return
    if registration is not None and unregistered:
        raise ValueError("give either registration= (a pre-registered run) or unregistered=True, not both")
    if registration is None:
        if unregistered:
            return
        raise UnregisteredTestSeeds(
            f"evaluate refuses test-split seeds ({len(test)} of them, e.g. {test[0]}) without a pre-registration: "
            "pass registration=require_preregistered(path, plan) (uanb.studies.preregistration), or "
            "unregistered=True for an exploratory run whose records are marked and never count for a "
            "pre-registered table")
    if not isinstance(registration, Registration):
        raise TypeError("registration must be a Registration from require_preregistered, "
                        f"got {type(registration).__name__}")
    outside = [(t, s) for t in tasks for s in test if s not in registration.seeds.get(t, frozenset())]
    if outside:
        raise UnregisteredTestSeeds(f"{len(outside)} (task, seed) pairs are not pre-registered in "
                                    f"{registration.path}, e.g. {outside[0]}")
    other = sorted(set(config_ids) - registration.config_ids)
    if other:
        raise UnregisteredTestSeeds(f"{len(other)} of the run's configurations (policy, precision, methods with "
                                    f"tau, temperatures) are not the ones {registration.path} registers")
