"""Interactive controls for the notebooks, with a static fallback when nobody is watching.

Headless runs (papermill, nbval, CI) set ``UANB_HEADLESS=1``; there, and wherever ipywidgets
is missing, each control draws one static figure instead, so executed notebooks hold a
picture rather than a dead widget.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any


def is_headless() -> bool:
    """True when widgets cannot be used: UANB_HEADLESS is set, or ipywidgets is missing."""
    if os.environ.get("UANB_HEADLESS", "").strip().lower() not in ("", "0", "false", "no"):
        return True
    try:
        import ipywidgets  # noqa: F401
    except ImportError:
        return True
    try:
        from IPython import get_ipython
    except ImportError:
        return True
    shell = get_ipython()
    return shell is None or not hasattr(shell, "kernel")


HEADLESS_NOTE = "(headless run: the static figure above stands in for this slider)"


def readout_html(text: str, **values: float | int) -> str:
    """The HTML of an explorer's readout: ``text`` and the package's values for the current
    setting as ``data-*`` attributes (what a browser test reads back)."""
    import html

    attrs = " ".join(f'data-{k.replace("_", "-")}="{v if isinstance(v, int) else float(v)!r}"'
                     for k, v in values.items())
    return f'<span class="uanb-readout" {attrs}>{html.escape(text)}</span>'


def log_slider_explorer(
    draw: Callable[[float], Any],
    value: float,
    low: float,
    high: float,
    description: str,
    describe: Callable[[float], str] | None = None,
) -> Any:
    """A log-scale slider that redraws the figure ``draw(value)`` live, with the readout
    ``describe(value)`` (HTML, see :func:`readout_html`) above it when given.

    Headless, nothing is drawn: the notebook shows a static figure of a few values instead,
    and this prints a note saying so. Returns the widget (or None when headless).
    """
    if is_headless():
        print(HEADLESS_NOTE)
        return None
    import math

    import ipywidgets as widgets
    import matplotlib.pyplot as plt
    from IPython.display import display

    out = widgets.Output()
    readout = widgets.HTML()
    slider = widgets.FloatLogSlider(value=value, base=10, min=math.log10(low), max=math.log10(high),
                                    step=0.02, description=description, continuous_update=False)

    def redraw(change: Any = None) -> None:
        if describe is not None:
            readout.value = describe(slider.value)
        with out:
            out.clear_output(wait=True)
            fig = draw(slider.value)
            display(fig)
            plt.close(fig)

    slider.observe(redraw, names="value")
    redraw()
    box = widgets.VBox([slider, readout, out] if describe is not None else [slider, out])
    display(box)
    return box


def temperature_explorer(logits: Any, labels: Any, fitted: float, n_bins: int = 15) -> Any:
    """Reliability diagram of softmax(logits / T) under a live T slider starting at T = 1, with
    the ECE of that T as its readout."""
    from .calibration import apply_temperature, expected_calibration_error, top_label_pairs
    from .plots.calibration import reliability_diagrams

    def pairs(t: float) -> tuple[Any, Any]:
        return top_label_pairs(apply_temperature(logits, t, logits.ndim - 1), labels)

    last: dict[float, Any] = {}  # describe(t) then draw(t): the pairs of one T computed once

    def pairs_of(t: float) -> Any:
        if t not in last:
            last.clear()
            last[t] = pairs(t)
        return last[t]

    def draw(t: float) -> Any:
        tag = " (fitted)" if abs(t - fitted) < 0.01 * fitted else ""
        return reliability_diagrams({f"T = {t:.2f}{tag}": pairs_of(t)}, n_bins)

    def describe(t: float) -> str:
        ece = expected_calibration_error(*pairs_of(t), n_bins=n_bins)
        return readout_html(f"T = {t:.3g}: ECE = {100 * ece:.2f} % ({n_bins} bins)", temperature=float(t),
                            ece=float(ece))

    return log_slider_explorer(draw, value=1.0, low=0.1, high=100.0, description="T", describe=describe)


def ua_explorer(logits: Any, tau: float = 3.0, temperature: float = 1.0, metric: str = "l2") -> Any:
    """S(a) with greedy and UA marked, under live τ and T sliders; the readout gives the
    cells :func:`uanb.selection.ua_select` and :func:`~uanb.selection.greedy` choose there.

    Headless (see :func:`is_headless`), nothing is drawn: the notebook shows a
    static grid of (τ, T) values instead, and this prints a note saying so. Returns the widget
    (or None when headless).
    """
    from .plots.selection import tau_temperature_grid
    from .selection import greedy, ua_select
    from .teaching.selection_demos import softmax_grid

    if is_headless():
        print(HEADLESS_NOTE.replace("this slider", "these sliders"))
        return None
    import ipywidgets as widgets
    import matplotlib.pyplot as plt
    from IPython.display import display

    out = widgets.Output()
    # from 1.25 cells: at τ ≤ 1 (open ball) the neighbourhood is the cell alone, which ua_select
    # refuses (UA would be the argmax; notebook 02's τ curve shows that limit)
    tau_slider = widgets.FloatSlider(value=max(float(tau), 1.25), min=1.25, max=15.0, step=0.25, description="τ",
                                     continuous_update=False)
    t_slider = widgets.FloatLogSlider(value=temperature, base=10, min=-2, max=2, step=0.02, description="T",
                                      continuous_update=False)

    readout = widgets.HTML()

    def redraw(change: Any = None) -> None:
        tau, t = float(tau_slider.value), float(t_slider.value)
        p = softmax_grid(logits, t)  # what the figure shows
        u, g = ua_select(p, tau, metric), greedy(p)
        readout.value = readout_html(f"τ = {tau:g}, T = {t:.3g}: UA picks {tuple(int(i) for i in u)}, greedy "
                                     f"{tuple(int(i) for i in g)}", tau=tau, temperature=t, ua_row=int(u[0]),
                                     ua_col=int(u[1]), greedy_row=int(g[0]), greedy_col=int(g[1]))
        with out:
            out.clear_output(wait=True)
            fig = tau_temperature_grid(logits, [tau_slider.value], [t_slider.value], metric)
            display(fig)
            plt.close(fig)

    tau_slider.observe(redraw, names="value")
    t_slider.observe(redraw, names="value")
    redraw()
    box = widgets.VBox([widgets.HBox([tau_slider, t_slider]), readout, out])
    display(box)
    return box
