"""Plausible wrong answers to notebook 09's graded exercises: each must fail its exercise's tests."""

WRONG = {
    "09-pick-levels": [
        # a tie goes to the later snapshot
        """import numpy as np
def pick_levels(temps, targets):
    temps = np.asarray(temps, float); taken, out = set(), []
    for target in targets:
        d = np.abs(temps - target)
        i = int(len(d) - 1 - np.argmin(d[::-1]))
        while i < len(temps) and i in taken:
            i += 1
        out.append(i if i < len(temps) else None)
        if i < len(temps):
            taken.add(i)
    return out
""",
        # two targets may take the same snapshot
        """import numpy as np
def pick_levels(temps, targets):
    temps = np.asarray(temps, float)
    return [int(np.argmin(np.abs(temps - t))) for t in targets]
""",
    ],
    "09-nll-at-temperature": [
        # multiplies the logits by T instead of dividing
        """import numpy as np
from scipy.special import log_softmax
def nll_at_temperature(logits, targets, T):
    z = np.asarray(logits, float) * T
    return float(-np.mean(log_softmax(z, axis=1)[np.arange(len(z)), np.asarray(targets)]))
""",
        # softmax without the max shift: overflows on a sharp head's logits
        """import numpy as np
def nll_at_temperature(logits, targets, T):
    z = np.exp(np.asarray(logits, float) / T)
    p = z / z.sum(axis=1, keepdims=True)
    return float(-np.mean(np.log(p[np.arange(len(z)), np.asarray(targets)])))
""",
    ],
}
