"""Figures of notebook 02 (uncertainty-aware selection), and its two-slider explorer.

Each figure function returns a matplotlib Figure (nothing is shown or saved); save with
:func:`uanb.artifacts.save_figure`. Markers take the kit's mark colours
(:data:`uanb.plots.style.MARK_COLOURS`, the same in every figure): greedy a hollow white circle
(the cell it picks stays visible inside), Algorithm 1 a sky-blue ``+``, Algorithm 2 a hollow
orange square (colours that stand out on ``viridis``, not the arms' line colours). Each figure draws in the kit's style
(:mod:`uanb.plots.style`): curves that stand for an arm take its colour, the rest the Okabe–Ito
palette, and no text is below :data:`~uanb.plots.style.MIN_FONT_PT`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..selection import gaussian_blur, gaussian_select, greedy, neighbourhood_sum, ua_select
from ..teaching.selection_demos import softmax_grid
from .calibration import (
    GAP_COLOUR,
    NEUTRAL_ALPHA,
    OUTPUT_COLOUR,
    REFERENCE_COLOUR,
    SERIES_COLOURS,
    _pyplot,
    heatmap_panels,
)
from .style import MARK_COLOURS, MIN_FONT_PT, OKABE_ITO, method_colour, rc

GREEDY_STYLE = "wo"  # heatmap_panels format strings (the circle is made hollow and UA's + coloured afterwards)
UA_STYLE = "+"
UA_COLOUR = MARK_COLOURS["ua"]  # Algorithm 1's choice
SPARSE_COLOUR = MARK_COLOURS["sparse"]
MARKERS = {
    "greedy": {"marker": "o", "markerfacecolor": "none", "color": "white", "markersize": 13,
               "markeredgewidth": 2.0},
    "UA (Algorithm 1)": {"marker": "+", "color": UA_COLOUR, "markersize": 14, "markeredgewidth": 2.2},
    "Algorithm 2": {"marker": "s", "markerfacecolor": "none", "color": SPARSE_COLOUR, "markersize": 11,
                    "markeredgewidth": 2.0},
}


def _mark(ax, index: Sequence[int], kind: str, label: bool = True) -> None:
    style = dict(MARKERS[kind])
    colour = style.pop("color")
    ax.plot(index[1], index[0], linestyle="none", color=colour, label=kind if label else None, **style)


def _heat_legend(ax) -> None:
    leg = ax.legend(fontsize=MIN_FONT_PT, loc="lower right", facecolor="#444444", framealpha=0.8)
    for text in leg.get_texts():
        text.set_color("white")


def toy_selection_figure(logits: np.ndarray, temperature: float, tau: float, metric: str = "l2",
                         closed: bool = False):
    """Logits z, p̃ = softmax(z/T) and S(a) side by side, greedy and UA marked on each."""
    p = softmax_grid(logits, temperature)
    s = neighbourhood_sum(p, tau, metric, closed=closed)
    g, u = greedy(p), ua_select(p, tau, metric, closed=closed)
    where = "≤" if closed else "<"
    panels = {
        "logits z": logits,
        f"p̃ = softmax(z / T), T = {temperature:g}": p,
        f"S(a) = Σ p̃(a′) over d {where} {tau:g} ({metric})": s,
    }
    marks = [(g[0], g[1], GREEDY_STYLE, "greedy"), (u[0], u[1], UA_STYLE, "UA (Algorithm 1)")]
    with rc():
        fig = heatmap_panels(panels, markers={title: marks for title in panels})
        for ax in fig.axes:
            for line in ax.lines:
                if line.get_label() == "greedy":
                    line.set_markerfacecolor("none")
                    line.set_markersize(MARKERS["greedy"]["markersize"])
                elif line.get_label() == "UA (Algorithm 1)":
                    line.set_color(UA_COLOUR)
            ax.legend(fontsize=MIN_FONT_PT, loc="lower right")  # rebuilt so that it shows the hollow circle
    return fig


def temperature_choice_figure(temperatures: Sequence[float], toy_distances: Mapping[str, Sequence[float]],
                              greedy_limit: float, object_temperature: float, edge_rows: Sequence[int],
                              edge_full_row: int, tau_toy: float, tau_edge: float):
    """Algorithm 1's choice against T: on the toy (distance to the spike and to the object
    centre, with the three regimes shaded) and on the border object (row of the choice);
    greedy never moves."""
    plt = _pyplot()
    t = np.asarray(temperatures, dtype=float)
    top = 1.25 * max(max(toy_distances["spike"]), max(toy_distances["object"]))
    greedy_colour = method_colour("greedy")
    bands = [(t[0], greedy_limit, greedy_colour, f"UA = greedy (T < {greedy_limit:.2g})", 90),
             (greedy_limit, object_temperature, GAP_COLOUR, "next to the spike", 90),
             (object_temperature, t[-1], OUTPUT_COLOUR, f"UA = the object centre (T > {object_temperature:.2g})", 0)]
    with rc():
        fig, axes = plt.subplots(1, 2, figsize=(11.5, 4.0))
        ax = axes[0]
        for lo, hi, colour, text, rotation in bands:
            ax.axvspan(lo, hi, color=colour, alpha=0.10, linewidth=0)
            ax.text(np.sqrt(lo * hi), 0.45 * top if rotation else 0.97 * top, text, ha="center",
                    va="center" if rotation else "top", rotation=rotation, fontsize=MIN_FONT_PT,
                    color=REFERENCE_COLOUR)
        ax.step(t, toy_distances["spike"], where="mid", color=GAP_COLOUR, linewidth=2,
                label="UA: distance to the spike")
        ax.step(t, toy_distances["object"], where="mid", color=OUTPUT_COLOUR, linewidth=2,
                label="UA: distance to the object centre")
        ax.axhline(0, color=greedy_colour, linestyle=":", linewidth=1.5, label="greedy: the spike at every T")
        ax.set_xscale("log")
        ax.set_xlim(t[0], t[-1])
        ax.set_ylim(-1, top)
        ax.set_xlabel("temperature T (log scale)")
        ax.set_ylabel("distance (cells)")
        ax.set_title(f"toy heatmap, L2, τ = {tau_toy:g}")
        ax.legend(fontsize=MIN_FONT_PT, loc="center right")
        ax = axes[1]
        ax.step(t, edge_rows, where="mid", color=OUTPUT_COLOUR, linewidth=2, label="UA: row of the choice")
        ax.axhline(0, color=greedy_colour, linestyle=":", linewidth=1.5, label="greedy: row 0 (the border)")
        ax.axhline(edge_full_row, color=GAP_COLOUR, linestyle="--", linewidth=1.2,
                   label=f"row {edge_full_row}: first row with all |N(a)| neighbours")
        ax.set_xscale("log")
        ax.set_xlim(t[0], t[-1])
        ax.set_ylim(-0.5, edge_full_row + 1.5)
        ax.set_xlabel("temperature T (log scale)")
        ax.set_ylabel("row (0 = border; cells)")
        ax.set_title(f"object centred on the border, L2, τ = {tau_edge:g}")
        ax.legend(fontsize=MIN_FONT_PT, loc="upper left")
        fig.tight_layout()
    return fig


def neighbourhood_stencils_figure(stencils: Mapping[str, np.ndarray]):
    """Each neighbourhood (title → integer offsets (K, 2)) as filled cells around the centre."""
    plt = _pyplot()
    n = len(stencils)
    reach = max(int(np.abs(o).max()) for o in stencils.values()) + 1
    with rc():
        fig, axes = plt.subplots(1, n, figsize=(2.5 * n, 3.1), squeeze=False)
        for ax, (title, offsets) in zip(axes[0], stencils.items()):
            img = np.zeros((2 * reach + 1, 2 * reach + 1))
            img[offsets[:, 0] + reach, offsets[:, 1] + reach] = 1.0
            img[reach, reach] = 2.0
            ax.imshow(img, cmap="Blues", vmin=0, vmax=2.4)
            ax.set_xticks(np.arange(-0.5, 2 * reach + 1, 1), minor=True)
            ax.set_yticks(np.arange(-0.5, 2 * reach + 1, 1), minor=True)
            ax.grid(which="minor", color="white", linewidth=0.5)
            ax.tick_params(which="both", length=0, labelbottom=False, labelleft=False)
            ax.set_title(f"{title}: |N| = {len(offsets)}", fontsize=9)
        fig.tight_layout()
    return fig


def tau_sweep_figure(taus: Sequence[float], curves: Mapping[str, Sequence[float]], spike_distance: float,
                     temperature: float):
    """Distance of Algorithm 1's choice from the object centre against τ, one line per metric."""
    plt = _pyplot()
    colours = {"l2": OUTPUT_COLOUR, "linf": GAP_COLOUR, "l1": OKABE_ITO["bluish green"]}
    with rc():
        fig, ax = plt.subplots(figsize=(7.5, 3.8))
        for label, values in curves.items():
            metric = label.split(",")[0]
            ax.step(taus, values, where="post", color=colours.get(metric, REFERENCE_COLOUR),
                    linestyle="--" if "closed" in label else "-", linewidth=1.8, label=label)
        ax.axhline(spike_distance, color=method_colour("greedy"), linestyle=":", linewidth=1.2)
        ax.text(taus[-1], spike_distance, "the spike (greedy's choice)", ha="right", va="bottom",
                fontsize=MIN_FONT_PT, color=method_colour("greedy"))
        ax.set_xlabel("τ (cells)")
        ax.set_ylabel("distance from the object centre (cells)")
        ax.set_title(f"UA's choice against τ on the toy heatmap (T = {temperature:g})")
        ax.set_ylim(-1, spike_distance + 3)
        ax.legend(fontsize=MIN_FONT_PT, ncol=3, loc="upper right", bbox_to_anchor=(1.0, 0.88))
        fig.tight_layout()
    return fig


def _sum_panel(ax, logits: np.ndarray, tau: float, temperature: float, metric: str, closed: bool) -> None:
    p = softmax_grid(logits, temperature)
    s = neighbourhood_sum(p, tau, metric, closed=closed)
    ax.imshow(s, cmap="viridis")
    _mark(ax, greedy(p), "greedy")
    _mark(ax, ua_select(p, tau, metric, closed=closed), "UA (Algorithm 1)")
    ax.set_xticks([])
    ax.set_yticks([])


def tau_temperature_grid(logits: np.ndarray, taus: Sequence[float], temperatures: Sequence[float],
                         metric: str = "l2", closed: bool = False):
    """S(a) for every (τ, T): rows τ, columns T; greedy and UA marked (the static sliders)."""
    plt = _pyplot()
    with rc():
        fig, axes = plt.subplots(len(taus), len(temperatures), figsize=(2.6 * len(temperatures), 2.6 * len(taus)),
                                 squeeze=False)
        for i, tau in enumerate(taus):
            for j, t in enumerate(temperatures):
                ax = axes[i, j]
                _sum_panel(ax, logits, tau, t, metric, closed)
                if i == 0:
                    ax.set_title(f"T = {t:g}", fontsize=10)
                if j == 0:
                    ax.set_ylabel(f"τ = {tau:g}", fontsize=10)
        _heat_legend(axes[-1, -1])
        fig.suptitle(f"S(a) = Σ softmax(z/T)(a′) over d(a, a′) < τ ({metric})", fontsize=10)
        fig.tight_layout()
    return fig


def sparse_search_figure(probs: np.ndarray, search: Any, exact: Sequence[int], tau: float):
    """Algorithm 2 on a 2-D grid: log p̃ with the kept set, its mean c and the candidate
    square; and Algorithm 1's S(a) with the same marks."""
    plt = _pyplot()
    p = np.asarray(probs, dtype=np.float64)
    s = neighbourhood_sum(p, tau)
    g = greedy(p)
    kept = np.stack(np.unravel_index(search.kept, p.shape), axis=1)
    lo, hi = search.candidates.min(axis=0), search.candidates.max(axis=0)
    panels = [(np.log10(p), "log₁₀ p̃ and Algorithm 2's steps"), (s, f"Algorithm 1's S(a), τ = {tau:g}")]
    with rc():
        fig, axes = plt.subplots(1, 2, figsize=(10, 4.9))
        for k, (ax, (img, title)) in enumerate(zip(axes, panels)):
            ax.imshow(img, cmap="viridis")
            if k == 0:
                ax.plot(kept[:, 1], kept[:, 0], ".", color="#dddddd", markersize=1.5,
                        label=f"kept A′ ({len(kept)} cells, p̃ > 1/|A|)")
                ax.plot(search.centre[1], search.centre[0], "*", color=OKABE_ITO["yellow"], markersize=13,
                        markeredgecolor=REFERENCE_COLOUR, label="c = mean index of A′")
            ax.add_patch(plt.Rectangle((lo[1] - 0.5, lo[0] - 0.5), hi[1] - lo[1] + 1, hi[0] - lo[0] + 1,
                                       fill=False, edgecolor=SPARSE_COLOUR, linewidth=1.8,
                                       label="candidate square ℋ" if k == 0 else None))
            _mark(ax, g, "greedy", label=k == 0)
            _mark(ax, search.choice, "Algorithm 2", label=k == 0)
            _mark(ax, exact, "UA (Algorithm 1)", label=k == 0)
            ax.set_title(title, fontsize=10)
            ax.set_xticks([])
            ax.set_yticks([])
        leg = fig.legend(*axes[0].get_legend_handles_labels(), loc="lower center", ncol=3, fontsize=MIN_FONT_PT,
                         facecolor="#444444", framealpha=0.9)
        for text in leg.get_texts():
            text.set_color("white")
        leg.legend_handles[0].set_markersize(7)  # the kept cells' dots, enlarged in the legend only
        fig.tight_layout(rect=(0, 0.11, 1, 1))
    return fig


def rvt_gaussian_figure(toy_probs: np.ndarray, rotation_probs: np.ndarray, sigma: float = 3.0, radius: int = 1,
                        bin_degrees: float = 5.0):
    """RVT's blur: its kernel beside a box, the blurred toy heatmap, and a rotation axis
    blurred with zero padding (RVT) and with wrap-around."""
    from ..selection import gaussian_weights

    plt = _pyplot()
    offsets = np.arange(-5, 6)
    wide = gaussian_weights(1.5, 5)
    rvt = np.zeros(len(offsets))
    rvt[5 - radius:5 + radius + 1] = gaussian_weights(sigma, radius)
    blurred = gaussian_blur(toy_probs, sigma, radius)
    angles = np.arange(len(rotation_probs)) * bin_degrees
    zero = gaussian_blur(rotation_probs, sigma, radius)
    wrap = gaussian_blur(rotation_probs, sigma, radius, periodic=True)
    # RVT's blur (zero padding) is the gaussian arm's colour, wrap-around the circular arm's
    rvt_colour, wrap_colour = method_colour("gaussian_cal"), method_colour("gaussian_cal_circular")
    with rc():
        fig = plt.figure(figsize=(13, 3.9))
        grid = fig.add_gridspec(1, 3, width_ratios=[1, 1, 1.9])
        ax = fig.add_subplot(grid[0])
        ax.bar(offsets - 0.2, rvt, width=0.4, color=rvt_colour, label=f"RVT: σ = {sigma:g}, radius {radius}")
        ax.bar(offsets + 0.2, wide, width=0.4, color=GAP_COLOUR, label="σ = 1.5, radius 5")
        ax.hlines(1 / (2 * radius + 1), -radius - 0.5, radius + 0.5, color=REFERENCE_COLOUR, linestyle=":",
                  linewidth=1.5, label=f"box of {2 * radius + 1}: 1/{2 * radius + 1}")
        ax.set_xlabel("offset j (cells)")
        ax.set_ylabel("weight w(j)")
        ax.set_title("1-D kernels (2-D = outer product)", fontsize=10)
        ax.set_ylim(0, 0.45)
        ax.legend(fontsize=MIN_FONT_PT, loc="upper left")
        ax = fig.add_subplot(grid[1])
        ax.imshow(blurred, cmap="viridis")
        _mark(ax, greedy(toy_probs), "greedy")
        _mark(ax, gaussian_select(toy_probs, sigma, radius), "UA (Algorithm 1)")
        ax.lines[-1].set_label("argmax of the blur")
        _heat_legend(ax)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(f"toy p̃ blurred ({2 * radius + 1}×{2 * radius + 1}, σ = {sigma:g})", fontsize=10)
        ax = fig.add_subplot(grid[2])
        ax.bar(angles, rotation_probs, width=0.8 * bin_degrees, color=REFERENCE_COLOUR, alpha=NEUTRAL_ALPHA,
               label=f"p̃ per {bin_degrees:g}° bin")
        ax.plot(angles, wrap, "s-", color=wrap_colour, markersize=3, linewidth=2.5, label="blur, wrap-around")
        ax.plot(angles, zero, "o--", color=rvt_colour, markersize=4, linewidth=1.2, label="blur, zero padding (RVT)")
        for values, colour, name in ((zero, rvt_colour, "zero padding"), (wrap, wrap_colour, "wrap-around")):
            best = int(np.argmax(values))
            ax.annotate(f"argmax, {name}: {angles[best]:g}°", (angles[best], values[best]),
                        xytext=(0, 18 if name == "wrap-around" else 30), textcoords="offset points",
                        ha="left" if best < len(angles) / 4 else "center", fontsize=MIN_FONT_PT, color=colour,
                        arrowprops={"arrowstyle": "->", "color": colour})
        ax.set_xlim(-bin_degrees, 360)
        ax.set_ylim(0, 1.45 * float(max(rotation_probs.max(), wrap.max())))
        ax.set_xlabel("angle (degrees); 355° and 0° are neighbours")
        ax.set_ylabel("probability")
        ax.set_title(f"a periodic rotation axis ({len(rotation_probs)} bins)", fontsize=10)
        ax.legend(fontsize=MIN_FONT_PT, loc="upper center")
        fig.tight_layout()
    return fig


def authors_division_figure(paper_probs: np.ndarray, authors_probs: np.ndarray, paper_scores: np.ndarray,
                            paper_counts: np.ndarray, authors_scores: np.ndarray, authors_counts: np.ndarray,
                            temperature: float, k: int = 4000):
    """softmax(z/T) (the paper) against softmax(softmax(z)/T) (the authors' PerAct code): the
    top-k probabilities, and Algorithm 2's scores against the count of kept voxels within τ."""
    plt = _pyplot()
    size = paper_probs.size
    rank = np.arange(1, k + 1)
    # the paper's Algorithm 2 is the sparse arm's colour, the authors' division their variant's
    paper_colour, authors_colour = method_colour("sparse_cal"), method_colour("authors_division")
    with rc():
        fig, axes = plt.subplots(1, 3, figsize=(13, 3.9))
        ax = axes[0]
        for p, colour, label in ((paper_probs, paper_colour, "paper: softmax(z / T)"),
                                 (authors_probs, authors_colour, "authors' code: softmax(softmax(z) / T)")):
            top = np.sort(p.ravel())[::-1][:k]
            ax.plot(rank, top, color=colour, linewidth=2, label=label)
        ax.axhline(1 / size, color=REFERENCE_COLOUR, linestyle=":", linewidth=1, label="1/|A| (uniform)")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("rank of the voxel")
        ax.set_ylabel("probability")
        ax.set_title(f"top {k} of {size:,} voxels, T = {temperature:g}", fontsize=10)
        ax.legend(fontsize=MIN_FONT_PT)
        for ax, scores, counts, colour, who, symbol in (
                (axes[1], paper_scores, paper_counts, paper_colour, "paper", "p̃"),
                (axes[2], authors_scores, authors_counts, authors_colour, "authors' code", "p′")):
            ax.plot(counts, scores, ".", color=colour, markersize=3)
            best = int(np.argmax(scores))
            ax.plot(counts[best], scores[best], "*", color=REFERENCE_COLOUR, markersize=12,
                    label="Algorithm 2's choice")
            r = np.corrcoef(counts, scores)[0, 1]
            ax.set_xlabel("kept voxels within τ of the candidate (count)")
            ax.set_ylabel(f"score: Σ {symbol} over them")
            ax.set_title(f"{who}: correlation {r:.4f}", fontsize=10)
            ax.legend(fontsize=MIN_FONT_PT, loc="upper left")
        fig.tight_layout()
    return fig


#: the colour of each selector of :data:`uanb.teaching.selection_demos.SPEED_METHODS`: the exact
#: Algorithm 1 the exact arm's, the k-d tree Algorithm 2 the sparse arm's, the authors' dense code
#: their variant's (:func:`uanb.plots.style.method_colour`); the brute force black, the FFT orange
SPEED_COLOURS = {"brute force, O(|A|²)": REFERENCE_COLOUR,
                 "Algorithm 2, dense matrix": method_colour("authors_division"),
                 "Algorithm 2, k-d tree": method_colour("sparse_cal"),
                 "Algorithm 1, full sum (FFT)": OKABE_ITO["orange"], "Algorithm 1, exact (uanb)": UA_COLOUR}


def speed_figure(rows: Sequence[Mapping[str, Any]]):
    """Median time against the number of actions |A| (n³ grids), one line per method."""
    plt = _pyplot()
    methods = list(dict.fromkeys(r["method"] for r in rows))
    styles = ["o-", "s--", "^-", "v:", "D-"]
    with rc():
        fig, ax = plt.subplots(figsize=(7.5, 4.4))
        for k, (m, style) in enumerate(zip(methods, styles)):
            colour = SPEED_COLOURS.get(m, SERIES_COLOURS[k % len(SERIES_COLOURS)])
            sel = [r for r in rows if r["method"] == m]
            ax.plot([r["cells"] for r in sel], [1e3 * r["seconds"] for r in sel], style, color=colour, label=m)
            if m.startswith("brute") and sel:
                largest = max(r["cells"] for r in rows)
                last = sel[-1]
                cells = np.geomspace(last["cells"], largest, 20)
                ax.plot(cells, 1e3 * last["seconds"] * (cells / last["cells"]) ** 2, ":", color=colour,
                        label="brute force, extrapolated ∝ |A|²")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("number of actions |A| (n × n × n grid)")
        ax.set_ylabel("median time (ms)")
        ax.set_title("one selection, L2 ball, τ = 5 cells", fontsize=10)
        ax.grid(True, which="major", alpha=0.3)
        ax.legend(fontsize=MIN_FONT_PT)
        fig.tight_layout()
    return fig



__all__ = [
    "authors_division_figure", "neighbourhood_stencils_figure", "rvt_gaussian_figure", "sparse_search_figure",
    "speed_figure", "tau_sweep_figure", "tau_temperature_grid", "temperature_choice_figure",
    "toy_selection_figure",
]
