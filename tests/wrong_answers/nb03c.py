"""Plausible wrong answers to notebook 03c's graded exercises: each must fail its exercise's tests."""

WRONG = {
    "03c-paired-difference": [
        # unpaired SE: √(s_a²/n + s_b²/n) over the common seeds
        """import math
import numpy as np
def paired_difference(a, b):
    common = sorted(set(a) & set(b))
    x = np.array([a[s] for s in common], float); y = np.array([b[s] for s in common], float)
    return float((x - y).mean()), math.sqrt(x.var(ddof=1) / len(x) + y.var(ddof=1) / len(y))
""",
        # each method's mean over its own seeds, not over the seeds both finished
        """import math
import numpy as np
def paired_difference(a, b):
    common = sorted(set(a) & set(b))
    d = np.array([a[s] - b[s] for s in common], float)
    return float(np.mean(list(a.values())) - np.mean(list(b.values()))), float(d.std(ddof=1) / math.sqrt(len(d)))
""",
        # the population standard deviation (ddof = 0)
        """import math
import numpy as np
def paired_difference(a, b):
    common = sorted(set(a) & set(b))
    d = np.array([a[s] - b[s] for s in common], float)
    return float(d.mean()), float(d.std() / math.sqrt(len(d)))
""",
    ],
    "03c-binomial-se": [
        # the sample standard deviation over √n (ddof = 1), as for rewards
        """import math
import numpy as np
def success_se(successes):
    x = np.asarray(successes, float)
    return float(x.std(ddof=1) / math.sqrt(len(x)))
""",
        # √(p̂(1 − p̂)) / n
        """import math
import numpy as np
def success_se(successes):
    p = float(np.mean(successes))
    return math.sqrt(p * (1 - p)) / len(successes)
""",
    ],
}
