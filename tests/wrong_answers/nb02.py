"""Plausible wrong answers to notebook 02's graded exercises: each must fail its exercise's tests."""

WRONG = {
    "02-predict-t-star": [
        # Δ against the second-highest logit of the whole grid (the object), not the spike's neighbours
        """import numpy as np
def predicted_t_star(logits, tau):
    z = np.sort(np.asarray(logits, float).ravel())
    return float((z[-1] - z[-2]) / np.log(25 / np.finfo(float).eps))
""",
        # K = (2τ + 1)² cells of the square window, whatever the metric and the border
        """import numpy as np
def predicted_t_star(logits, tau):
    z = np.asarray(logits, float)
    top = np.unravel_index(np.argmax(z), z.shape)
    rows, cols = np.indices(z.shape)
    near = np.hypot(rows - top[0], cols - top[1]) < tau
    near[top] = False
    k = (2 * int(tau) + 1) ** 2
    return float((z[top] - z[near].max()) / np.log(k / np.finfo(float).eps))
""",
        # log base 10 instead of the natural logarithm
        """import numpy as np
def predicted_t_star(logits, tau):
    z = np.asarray(logits, float)
    top = np.unravel_index(np.argmax(z), z.shape)
    rows, cols = np.indices(z.shape)
    near = np.hypot(rows - top[0], cols - top[1]) < tau
    k = near.sum()
    near[top] = False
    return float((z[top] - z[near].max()) / np.log10(k / np.finfo(float).eps))
""",
    ],
    "02-box-sum": [
        # off by one: a window 2τ wide instead of 2τ + 1
        """import numpy as np
from scipy import signal
def box_sum(p, tau):
    return signal.convolve2d(np.asarray(p, float), np.ones((2 * tau, 2 * tau)), mode="same")
""",
        # scipy.ndimage's default border mode ("reflect") counts cells outside the grid
        """import numpy as np
from scipy import ndimage
def box_sum(p, tau):
    return ndimage.convolve(np.asarray(p, float), np.ones((2 * tau + 1, 2 * tau + 1)))
""",
        # the mean over the window, not the sum
        """import numpy as np
from scipy import ndimage
def box_sum(p, tau):
    return ndimage.uniform_filter(np.asarray(p, float), size=2 * tau + 1, mode="constant")
""",
    ],
    "02-weighted-centre": [
        # the plain mean of the kept positions (Algorithm 2 as it is)
        """import numpy as np
from uanb import selection as sel
def weighted_centre(probs, tau):
    return tuple(int(v) for v in sel.sparse_search(probs, tau).centre)
""",
        # weighted over every cell of the grid, not the kept set
        """import numpy as np
def weighted_centre(probs, tau):
    p = np.asarray(probs, float)
    coords = np.indices(p.shape).reshape(p.ndim, -1).T
    return tuple(int(v) for v in np.trunc(np.average(coords, axis=0, weights=p.ravel())))
""",
        # rounded instead of truncated
        """import numpy as np
from uanb import selection as sel
def weighted_centre(probs, tau):
    p = np.asarray(probs, float)
    kept = sel.sparse_search(p, tau).kept
    coords = np.stack(np.unravel_index(kept, p.shape), axis=1)
    return tuple(int(v) for v in np.round(np.average(coords, axis=0, weights=p.ravel()[kept])))
""",
    ],
    "02-ua-from-logits": [
        # the temperature applied to the probabilities instead of the logits
        """import numpy as np
from uanb import selection as sel
def ua_choice(logits, temperature, tau):
    z = np.asarray(logits, float)
    p = np.exp(z - z.max()); p /= p.sum()
    p = p / temperature; p /= p.sum()
    s = sel.neighbourhood_sum(p, tau)
    return tuple(int(i) for i in np.unravel_index(np.argmax(s), s.shape))
""",
        # the authors' PerAct code: a second softmax of p / T
        """import numpy as np
from uanb import selection as sel
def ua_choice(logits, temperature, tau):
    z = np.asarray(logits, float)
    p = np.exp(z - z.max()); p /= p.sum()
    q = np.exp(p / temperature); q /= q.sum()
    s = sel.neighbourhood_sum(q, tau)
    return tuple(int(i) for i in np.unravel_index(np.argmax(s), s.shape))
""",
        # multiplied by T instead of divided
        """import numpy as np
from uanb import selection as sel
def ua_choice(logits, temperature, tau):
    z = np.asarray(logits, float) * temperature
    p = np.exp(z - z.max()); p /= p.sum()
    s = sel.neighbourhood_sum(p, tau)
    return tuple(int(i) for i in np.unravel_index(np.argmax(s), s.shape))
""",
    ],
}
