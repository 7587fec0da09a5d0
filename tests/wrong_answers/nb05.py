"""Plausible wrong answers to notebook 05's graded exercises: each must fail its exercise's tests."""

WRONG = {
    "05-shared-nll": [
        # the temperature multiplies the logits instead of dividing them
        """import numpy as np
def shared_nll(logits_by_head, targets_by_head, T):
    total = 0.0
    for z, y in zip(logits_by_head, targets_by_head):
        u = np.asarray(z, float) * T
        u = u - u.max(axis=1, keepdims=True)
        log_p = u - np.log(np.exp(u).sum(axis=1, keepdims=True))
        total += float(-log_p[np.arange(len(y)), np.asarray(y)].mean())
    return total
""",
        # summed over rows instead of averaged: the heads with more rows dominate
        """import numpy as np
def shared_nll(logits_by_head, targets_by_head, T):
    total = 0.0
    for z, y in zip(logits_by_head, targets_by_head):
        u = np.asarray(z, float) / T
        u = u - u.max(axis=1, keepdims=True)
        log_p = u - np.log(np.exp(u).sum(axis=1, keepdims=True))
        total += float(-log_p[np.arange(len(y)), np.asarray(y)].sum())
    return total
""",
        # the heads averaged instead of summed
        """import numpy as np
def shared_nll(logits_by_head, targets_by_head, T):
    parts = []
    for z, y in zip(logits_by_head, targets_by_head):
        u = np.asarray(z, float) / T
        u = u - u.max(axis=1, keepdims=True)
        log_p = u - np.log(np.exp(u).sum(axis=1, keepdims=True))
        parts.append(float(-log_p[np.arange(len(y)), np.asarray(y)].mean()))
    return float(np.mean(parts))
""",
    ],
    "05-divided": [
        # the paper's logit division, not the authors' probability division
        """import numpy as np
def divided(z, T):
    u = np.asarray(z, float) / T
    p = np.exp(u - u.max())
    return p / p.sum()
""",
        # no second softmax: the probabilities divided by T and renormalised are the probabilities
        """import numpy as np
def divided(z, T):
    u = np.asarray(z, float)
    p = np.exp(u - u.max()); p /= p.sum()
    q = p / T
    return q / q.sum()
""",
        # each softmax over the last axis only, not over every entry
        """import numpy as np
def divided(z, T):
    u = np.asarray(z, float)
    p = np.exp(u - u.max(axis=-1, keepdims=True)); p /= p.sum(axis=-1, keepdims=True)
    q = np.exp((p - p.max(axis=-1, keepdims=True)) / T)
    return q / q.sum(axis=-1, keepdims=True)
""",
    ],
}
