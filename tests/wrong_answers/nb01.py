"""Plausible wrong answers to notebook 01's graded exercises: each must fail its exercise's tests."""

WRONG = {
    "01-ece-equal-width": [
        # equal-mass bins where equal-width were asked
        """import numpy as np
def ece_equal_width(confidences, correct, n_bins):
    c = np.asarray(confidences, float); y = np.asarray(correct, float)
    order = np.argsort(c)
    ece = 0.0
    for idx in np.array_split(order, n_bins):
        if len(idx):
            ece += len(idx) / len(c) * abs(y[idx].mean() - c[idx].mean())
    return ece
""",
        # unweighted mean of the bin gaps
        """import numpy as np
def ece_equal_width(confidences, correct, n_bins):
    c = np.asarray(confidences, float); y = np.asarray(correct, float)
    bins = np.clip(np.ceil(c * n_bins).astype(int) - 1, 0, n_bins - 1)
    gaps = [abs(y[bins == m].mean() - c[bins == m].mean()) for m in range(n_bins) if (bins == m).any()]
    return float(np.mean(gaps))
""",
    ],
    "01-temperature-on-logits": [
        # a temperature applied to probabilities instead of logits
        """import numpy as np
def calibrated_probabilities(logits, temperature):
    z = np.asarray(logits, float)
    p = np.exp(z - z.max(axis=-1, keepdims=True)); p /= p.sum(axis=-1, keepdims=True)
    q = p / temperature
    return q / q.sum(axis=-1, keepdims=True)
""",
        # multiplied instead of divided
        """import numpy as np
def calibrated_probabilities(logits, temperature):
    z = np.asarray(logits, float) * temperature
    e = np.exp(z - z.max(axis=-1, keepdims=True))
    return e / e.sum(axis=-1, keepdims=True)
""",
    ],
    "01-temperature-spread": [
        # one seed's draw reused for every seed
        """import numpy as np
from uanb import calibration as cal
from uanb.teaching import synthetic
def temperature_spread(n_cal, seeds):
    logits, expert, _ = synthetic.heatmap_logits(n_cal, (48, 48), np.random.default_rng(100))
    return [float(cal.fit_temperature(logits, expert).temperature) for _ in seeds]
""",
    ],
}
