"""A small torch classifier that becomes over-confident in seconds, for notebook 01.

Four overlapping 2-D Gaussian classes (the Bayes-optimal accuracy is well below 1) and a
wide MLP trained to near-zero training loss on few points: its held-out confidences are far
above its held-out accuracy, the regime where temperature scaling helps (Guo et al., 2017).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

CLASS_MEANS = np.array([[-1.0, -1.0], [1.0, -1.0], [-1.0, 1.0], [1.0, 1.0]])
"""Class centres of the 2-D mixture; with a class spread of 0.6 neighbouring classes overlap
(Bayes-optimal accuracy ≈ 0.91)."""


def gaussian_mixture(n: int, rng: np.random.Generator, spread: float = 0.6):
    """n points of the four-class mixture: features (n, 2) float32, labels (n,) int64."""
    labels = rng.integers(0, len(CLASS_MEANS), n)
    x = CLASS_MEANS[labels] + spread * rng.standard_normal((n, 2))
    return x.astype(np.float32), labels.astype(np.int64)


@dataclass
class Splits:
    """Disjoint train / calibration / test draws of the mixture."""

    x_train: np.ndarray
    y_train: np.ndarray
    x_cal: np.ndarray
    y_cal: np.ndarray
    x_test: np.ndarray
    y_test: np.ndarray


def make_splits(seed: int, n_train: int = 300, n_cal: int = 1000, n_test: int = 5000) -> Splits:
    """Three independent draws, each from its own generator spawned from ``seed``."""
    train_rng, cal_rng, test_rng = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(3))
    return Splits(*gaussian_mixture(n_train, train_rng), *gaussian_mixture(n_cal, cal_rng),
                  *gaussian_mixture(n_test, test_rng))


def train_overconfident_mlp(x: np.ndarray, y: np.ndarray, seed: int, hidden: int = 128,
                            steps: int = 1000, lr: float = 1e-2):
    """Full-batch Adam on cross-entropy, no regularisation, until it memorises the data.

    The initial weights come from a scoped RNG (``torch.random.fork_rng``), so the global
    torch RNG is left untouched and the same seed gives the same model.
    """
    import torch

    with torch.random.fork_rng():
        torch.manual_seed(seed)
        model = torch.nn.Sequential(
            torch.nn.Linear(2, hidden), torch.nn.ReLU(),
            torch.nn.Linear(hidden, hidden), torch.nn.ReLU(),
            torch.nn.Linear(hidden, len(CLASS_MEANS)),
        )
    xt, yt = torch.from_numpy(x), torch.from_numpy(y)
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    for _ in range(steps):
        opt.zero_grad()
        loss = torch.nn.functional.cross_entropy(model(xt), yt)
        loss.backward()
        opt.step()
    return model.eval()


def logits_of(model, x: np.ndarray) -> np.ndarray:
    """The model's logits for features x, as float64 numpy (n, classes)."""
    import torch

    with torch.no_grad():
        return model(torch.from_numpy(x)).double().numpy()
