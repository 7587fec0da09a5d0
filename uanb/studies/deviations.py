"""Every change made after a study's pre-registration, with its date and effect (none is also an
answer): what notebooks 04, 05 and 06 list under "Deviations from the pre-registration".

A pre-registration is never edited (:func:`uanb.studies.preregistration.write_preregistration`
refuses); what changed afterwards, or what a read of the records found the plan to mean, is
disclosed here instead, by the commit that made it.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Deviation:
    """One change after a pre-registration: when (UTC date), what changed, and its effect."""

    date: str
    what: str
    effect: str


_ECE_INTERVALS = ("the reported held-out ECE intervals are now the pre-registered percentile ones, BCa printed "
                  "beside them, each labelled; no episode, temperature, τ, pre-registered comparison or rule "
                  "changed, and claim 4's rule reads the percentile intervals")

DEVIATIONS: dict[str, tuple[Deviation, ...]] = {
    "04": (
        Deviation("2026-12-15",
                  "held-out ECE intervals: the pre-registration (08:56 UTC, e277c12) names the percentile bootstrap "
                  "over demonstrations; from 10:53 UTC the same day (4a1a8e2), while the test ran, the notebook "
                  "printed bias-corrected (BCa) intervals in its place", _ECE_INTERVALS),
    ),
    "05": (
        Deviation("2026-12-15",
                  "held-out ECE intervals: the pre-registration (20:18 UTC, e71829d) names the percentile bootstrap, "
                  "while the code had computed BCa intervals since 10:53 UTC (4a1a8e2): its text and the "
                  "implementation disagreed from the start", _ECE_INTERVALS),
        Deviation("2026-12-24",
                  "not a change but a finding after the test: the pre-registered exact_T1 and exact_cal at the swept "
                  "τ = 2 cm are one-voxel neighbourhoods on the 2 cm grid (open ball d < τ), greedy by construction "
                  "(0 of 17 676 translation keyframes moved)",
                  "their rows stand as registered, labelled one-voxel neighbourhood; the selectors now refuse "
                  "a one-cell τ, and exact Algorithm 1 gets its own pre-registered test (05b, seeds "
                  "13100-13199), which the exact-against-sparse comparison of notebooks 05 and 08 uses"),
    ),
    "06": (
        Deviation("2026-12-23",
                  "held-out ECE intervals: the pre-registration (d55a72a) names the percentile bootstrap, while the "
                  "code computed BCa intervals (since 4a1a8e2): its text and the implementation disagreed from the "
                  "start", _ECE_INTERVALS),
    ),
    "05b": (),
}


def deviation_rows(prefix: str) -> list[dict[str, str]]:
    """The deviations of study ``prefix`` ("04", "05", "06", "05b") as table rows; one row saying
    none when there are none."""
    try:
        found = DEVIATIONS[prefix]
    except KeyError:
        raise ValueError(f"no study {prefix!r}; studies: {', '.join(DEVIATIONS)}") from None
    if not found:
        return [{"date": "—", "what changed after the pre-registration": "none", "effect": "—"}]
    return [{"date": d.date, "what changed after the pre-registration": d.what, "effect": d.effect} for d in found]
