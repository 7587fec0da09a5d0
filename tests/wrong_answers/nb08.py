"""Plausible wrong answers to notebook 08's graded exercises: each must fail its exercise's tests."""

WRONG = {
    "08-table-i-se": [
        # the SEs averaged: as if the tasks' errors moved together
        """import numpy as np
def mean_over_tasks(means, ses):
    return float(np.mean(means)), float(np.mean(ses))
""",
        # the root of the summed variances without dividing by m: the SE of a sum, not of a mean
        """import numpy as np
def mean_over_tasks(means, ses):
    ses = np.asarray(ses, float)
    return float(np.mean(means)), float(np.sqrt(np.sum(ses ** 2)))
""",
        # divided by √m instead of m
        """import numpy as np
def mean_over_tasks(means, ses):
    ses = np.asarray(ses, float)
    return float(np.mean(means)), float(np.sqrt(np.sum(ses ** 2)) / np.sqrt(ses.size))
""",
    ],
    "08-verdict": [
        # one-sided: a significant loss reads as no difference
        """def verdict(diff, p, alpha=0.05):
    return "better" if diff > 0 and p <= alpha else "no difference"
""",
        # strict inequality: p exactly at alpha is not significant
        """def verdict(diff, p, alpha=0.05):
    if p < alpha and diff != 0:
        return "better" if diff > 0 else "worse"
    return "no difference"
""",
        # the sign alone decides
        """def verdict(diff, p, alpha=0.05):
    return "better" if diff > 0 else "worse" if diff < 0 else "no difference"
""",
    ],
}
