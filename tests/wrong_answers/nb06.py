"""Plausible wrong answers to notebook 06's graded exercises: each must fail its exercise's tests."""

WRONG = {
    "06-recover": [
        # the pixel truncated instead of rounded to the nearest centre
        """import numpy as np
def recover(heatmaps, pixels):
    h = np.asarray(heatmaps, float)
    v, height, width = h.shape
    rc = np.floor(np.asarray(pixels, float)).astype(int)
    inside = (rc[..., 0] >= 0) & (rc[..., 0] < height) & (rc[..., 1] >= 0) & (rc[..., 1] < width)
    rows, cols = np.clip(rc[..., 0], 0, height - 1), np.clip(rc[..., 1], 0, width - 1)
    return int(np.argmax((h[np.arange(v)[:, None], rows, cols] * inside).mean(axis=0)))
""",
        # a location outside the image clipped onto the border instead of reading 0
        """import numpy as np
def recover(heatmaps, pixels):
    h = np.asarray(heatmaps, float)
    v, height, width = h.shape
    rc = np.floor(np.asarray(pixels, float) + 0.5).astype(int)
    rows, cols = np.clip(rc[..., 0], 0, height - 1), np.clip(rc[..., 1], 0, width - 1)
    return int(np.argmax(h[np.arange(v)[:, None], rows, cols].mean(axis=0)))
""",
        # the views' maximum instead of their mean
        """import numpy as np
def recover(heatmaps, pixels):
    h = np.asarray(heatmaps, float)
    v, height, width = h.shape
    rc = np.floor(np.asarray(pixels, float) + 0.5).astype(int)
    inside = (rc[..., 0] >= 0) & (rc[..., 0] < height) & (rc[..., 1] >= 0) & (rc[..., 1] < width)
    rows, cols = np.clip(rc[..., 0], 0, height - 1), np.clip(rc[..., 1], 0, width - 1)
    return int(np.argmax((h[np.arange(v)[:, None], rows, cols] * inside).max(axis=0)))
""",
        # row and column swapped
        """import numpy as np
def recover(heatmaps, pixels):
    h = np.asarray(heatmaps, float)
    v, height, width = h.shape
    rc = np.floor(np.asarray(pixels, float) + 0.5).astype(int)[..., ::-1]
    inside = (rc[..., 0] >= 0) & (rc[..., 0] < height) & (rc[..., 1] >= 0) & (rc[..., 1] < width)
    rows, cols = np.clip(rc[..., 0], 0, height - 1), np.clip(rc[..., 1], 0, width - 1)
    return int(np.argmax((h[np.arange(v)[:, None], rows, cols] * inside).mean(axis=0)))
""",
    ],
    "06-blur-choice": [
        # circular in both cases: the seam always closed
        """import numpy as np
def blur_choice(p, circular):
    p = np.asarray(p, float)
    return int(np.argmax((np.roll(p, 1) + p + np.roll(p, -1)) / 3))
""",
        # zero padding in both cases: the authors' choice everywhere
        """import numpy as np
def blur_choice(p, circular):
    q = np.pad(np.asarray(p, float), 1)
    return int(np.argmax((q[:-2] + q[1:-1] + q[2:]) / 3))
""",
        # edge padding (the end bins repeated) instead of zero padding
        """import numpy as np
def blur_choice(p, circular):
    p = np.asarray(p, float)
    q = np.concatenate([p[-1:], p, p[:1]]) if circular else np.pad(p, 1, mode="edge")
    return int(np.argmax((q[:-2] + q[1:-1] + q[2:]) / 3))
""",
    ],
}
