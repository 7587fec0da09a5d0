"""Plausible wrong answers to notebook 04's graded exercises: each must fail its exercise's tests."""

WRONG = {
    "04-ua-pick": [
        # an off-by-one window: 2τ pixels wide instead of 2τ + 1
        """import numpy as np
from scipy.signal import fftconvolve
def ua_pick(logits, temperature, tau):
    z = np.asarray(logits, float) / temperature
    p = np.exp(z - z.max()); p /= p.sum()
    mass = fftconvolve(p, np.ones((2 * tau, 2 * tau)), mode="same")
    return tuple(int(i) for i in np.unravel_index(int(np.argmax(mass)), p.shape))
""",
        # the temperature applied to probabilities instead of logits
        """import numpy as np
from scipy.signal import fftconvolve
def ua_pick(logits, temperature, tau):
    z = np.asarray(logits, float)
    p = np.exp(z - z.max()); p /= p.sum()
    p = np.exp(p / temperature); p /= p.sum()
    mass = fftconvolve(p, np.ones((2 * tau + 1, 2 * tau + 1)), mode="same")
    return tuple(int(i) for i in np.unravel_index(int(np.argmax(mass)), p.shape))
""",
        # greedy: the argmax of the map itself
        """import numpy as np
def ua_pick(logits, temperature, tau):
    z = np.asarray(logits, float)
    return tuple(int(i) for i in np.unravel_index(int(np.argmax(z)), z.shape))
""",
    ],
    "04-four-task-paired": [
        # unpaired: the SE of the difference of two independent means
        """import numpy as np
def four_task_paired(ua, greedy):
    tasks = sorted(ua)
    seeds = sorted(set.intersection(*(set(ua[t]) & set(greedy[t]) for t in tasks)))
    a = np.array([np.mean([ua[t][s] for t in tasks]) for s in seeds])
    b = np.array([np.mean([greedy[t][s] for t in tasks]) for s in seeds])
    se = np.sqrt(a.var(ddof=1) / len(a) + b.var(ddof=1) / len(b))
    return float(a.mean() - b.mean()), float(se)
""",
        # all seeds of each method, not the shared ones
        """import numpy as np
def four_task_paired(ua, greedy):
    tasks = sorted(ua)
    a = np.mean([np.mean(list(ua[t].values())) for t in tasks])
    b = np.mean([np.mean(list(greedy[t].values())) for t in tasks])
    seeds = sorted(set.intersection(*(set(ua[t]) & set(greedy[t]) for t in tasks)))
    d = np.array([np.mean([ua[t][s] - greedy[t][s] for t in tasks]) for s in seeds])
    return float(a - b), float(d.std(ddof=1) / np.sqrt(len(d)))
""",
    ],
    "04-holm": [
        # Bonferroni
        """def holm_adjusted(p_values):
    m = len(p_values)
    return {k: min(1.0, m * p) for k, p in p_values.items()}
""",
        # no running maximum
        """def holm_adjusted(p_values):
    names = sorted(p_values, key=lambda k: p_values[k])
    m = len(names)
    return {n: min(1.0, (m - j) * p_values[n]) for j, n in enumerate(names)}
""",
    ],
}
