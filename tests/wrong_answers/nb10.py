"""Plausible wrong answers to notebook 10's graded exercises: each must fail its exercise's tests."""

WRONG = {
    "10-conformal-qhat": [
        # the plain empirical quantile: no finite-sample correction, interpolated
        """import numpy as np
def conformal_qhat(scores, alpha):
    return float(np.quantile(np.asarray(scores, float), 1 - alpha))
""",
        # the rank without the +1: ceil(n (1 - alpha)), and no refusal of a too-small alpha
        """import math
import numpy as np
def conformal_qhat(scores, alpha):
    s = np.sort(np.asarray(scores, float))
    return float(s[min(len(s), math.ceil(len(s) * (1 - alpha))) - 1])
""",
    ],
    "10-lac-set": [
        # thresholds the probability itself at qhat
        """import numpy as np
def lac_set(p, qhat):
    return np.asarray(p, float) >= qhat
""",
        # a strict inequality drops the cells exactly at the quantile
        """import numpy as np
def lac_set(p, qhat):
    return (1.0 - np.asarray(p, float)) < qhat
""",
    ],
}
