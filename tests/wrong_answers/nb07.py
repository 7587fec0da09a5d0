"""Plausible wrong answers to notebook 07's graded exercises: each must fail its exercise's tests."""

WRONG = {
    "07-peak-and-box-mass": [
        # an open box, |Δ| < τ: a window of 2τ − 1 pixels
        """import numpy as np
def peak_and_box_mass(p, rc, tau):
    p = np.asarray(p, float); r, c = rc
    box = p[max(0, r - tau + 1):r + tau, max(0, c - tau + 1):c + tau]
    return float(p[r, c]), float(box.sum())
""",
        # negative start indices wrap around at the image border
        """import numpy as np
def peak_and_box_mass(p, rc, tau):
    p = np.asarray(p, float); r, c = rc
    return float(p[r, c]), float(p[r - tau:r + tau + 1, c - tau:c + tau + 1].sum())
""",
    ],
    "07-difference-in-differences": [
        # unpaired: the drops' means subtracted, their SEs combined as if independent
        """import numpy as np
def difference_in_differences(greedy_plain, greedy_distractors, ua_plain, ua_distractors):
    seeds = sorted(set(greedy_plain) & set(greedy_distractors) & set(ua_plain) & set(ua_distractors))
    g = np.array([greedy_plain[s] - greedy_distractors[s] for s in seeds])
    u = np.array([ua_plain[s] - ua_distractors[s] for s in seeds])
    return float(g.mean() - u.mean()), float(np.sqrt(g.var(ddof=1) / len(g) + u.var(ddof=1) / len(u)))
""",
        # UA's drop minus greedy's (the sign reversed)
        """import numpy as np
def difference_in_differences(greedy_plain, greedy_distractors, ua_plain, ua_distractors):
    seeds = sorted(set(greedy_plain) & set(greedy_distractors) & set(ua_plain) & set(ua_distractors))
    d = np.array([(ua_plain[s] - ua_distractors[s]) - (greedy_plain[s] - greedy_distractors[s]) for s in seeds])
    return float(d.mean()), float(d.std(ddof=1) / np.sqrt(len(d)))
""",
    ],
}
