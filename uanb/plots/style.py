"""One figure style for the kit: a method keeps its colour everywhere, the palette is
colour-blind safe (Okabe and Ito's eight colours), and text stays legible in a paper column.

A figure drawn for a 3.3-inch column (:data:`COLUMN_IN`) with :func:`rc` applied has no text
below 8 pt (:data:`MIN_FONT_PT`); :func:`method_colour` gives each arm of every study its colour
by what it is (greedy grey; UA at T = 1 a light hue, calibrated the dark one of the same family
of selectors; the authors' variants green).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

#: Okabe and Ito's colour-blind-safe palette
OKABE_ITO: dict[str, str] = {"black": "#000000", "orange": "#E69F00", "sky blue": "#56B4E9",
                             "bluish green": "#009E73", "yellow": "#F0E442", "blue": "#0072B2",
                             "vermillion": "#D55E00", "reddish purple": "#CC79A7"}
GREY = "#7f7f7f"
#: a paper column's width (inches) and the smallest text size (points) at that width
COLUMN_IN = 3.3
FULL_WIDTH_IN = 7.0
MIN_FONT_PT = 8.0

#: every arm of the kit's studies, by name; :func:`method_colour` covers sweep names (``arm@τ``)
METHOD_COLOURS: dict[str, str] = {
    "greedy": GREY,
    # UA at T = 1: sky blue; calibrated: blue (the paper's sparse Algorithm 2 and CLIPort's pick-only UA)
    "sparse_T1": OKABE_ITO["sky blue"], "sparse_cal": OKABE_ITO["blue"],
    "ua_pick_T1": OKABE_ITO["sky blue"], "ua_pick_cal": OKABE_ITO["blue"],
    "gaussian_T1": OKABE_ITO["sky blue"], "gaussian_cal": OKABE_ITO["blue"],
    # both heads / circular padding: orange; exact Algorithm 1: vermillion
    "ua_both_T1": OKABE_ITO["yellow"], "ua_both_cal": OKABE_ITO["orange"],
    "gaussian_cal_circular": OKABE_ITO["orange"],
    "exact_T1": OKABE_ITO["reddish purple"], "exact_cal": OKABE_ITO["vermillion"],
    # the authors' deployed variants
    "authors_window": OKABE_ITO["bluish green"], "authors_division": OKABE_ITO["bluish green"],
}

#: marks on a heatmap, one colour per meaning in every figure (drawn to stand out on the colour maps):
#: greedy's argmax white, the UA choice sky blue, the expert bluish green, Algorithm 2's set orange
MARK_COLOURS: dict[str, str] = {"greedy": "#ffffff", "ua": OKABE_ITO["sky blue"], "expert": OKABE_ITO["bluish green"],
                                "sparse": OKABE_ITO["orange"]}


def method_colour(method: str) -> str:
    """The colour of ``method`` (a sweep's ``arm@τ`` and a size study's ``arm@τ|n=…`` take their
    arm's); ValueError for an arm the kit does not know, so a new arm gets its colour here."""
    arm = method.split("@")[0].split("|")[0]
    try:
        return METHOD_COLOURS[arm]
    except KeyError:
        raise ValueError(f"no colour for method {method!r}; known arms: {sorted(METHOD_COLOURS)}") from None


RC: dict[str, Any] = {"font.size": MIN_FONT_PT, "axes.titlesize": MIN_FONT_PT + 1, "axes.labelsize": MIN_FONT_PT,
                      "xtick.labelsize": MIN_FONT_PT, "ytick.labelsize": MIN_FONT_PT,
                      "legend.fontsize": MIN_FONT_PT, "figure.titlesize": MIN_FONT_PT + 1,
                      "axes.spines.top": False, "axes.spines.right": False, "savefig.dpi": 200}


@contextmanager
def rc() -> Iterator[None]:
    """Draw inside the block with the kit's style (:data:`RC`); matplotlib's settings return after."""
    import matplotlib as mpl

    with mpl.rc_context(RC):
        yield


def smallest_font_pt(fig: Any) -> float:
    """The smallest font size (pt) of any visible text of ``fig`` (its titles, labels, ticks, legends)."""
    from matplotlib.text import Text

    sizes = [t.get_fontsize() for t in fig.findobj(Text) if t.get_visible() and t.get_text().strip()]
    return float(min(sizes)) if sizes else float("inf")
