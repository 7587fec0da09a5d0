"""A small classifier that is over-confident by construction, and whose fit is reproducible.

Four overlapping 2-D Gaussian classes (the Bayes-optimal accuracy is well below 1) and a wide
random-feature network fitted to near-zero training loss on few points: its held-out
confidences are far above its held-out accuracy, the regime where temperature scaling helps
(Guo et al., 2017).

Why random features and not a fully trained MLP: training every layer of a network to
memorisation is chaotic. The same 1000 Adam steps on the same data gave fitted temperatures from
13.2 to 15.9 *in float64* on one machine, depending only on which CPU kernels summed the
matrix products (``MKL_ENABLE_INSTRUCTIONS``, ``ATEN_CPU_CAPABILITY``, thread count): last-bit
differences grow step by step into different networks. Here the hidden layer is fixed at a
seeded random draw and only the output layer is fitted, by minimising an L2-regularised
cross-entropy that is strictly convex. Its minimiser is unique, so any summation order reaches
the same logits to about 1e-8, and every number derived from them is stable across CPUs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import log_softmax, softmax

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


@dataclass
class RandomFeatureClassifier:
    """logits = [relu(x W + b), 1] V: a fixed random hidden layer and a fitted output layer.

    ``W`` (2, width) and ``b`` (width,) are drawn once from the seed; ``V`` (width + 1, classes)
    minimises mean cross-entropy + λ/2 ‖V‖² (λ = ``l2``), found by Newton's method to a gradient
    below ``1e-12``. ``iterations`` and ``gradient_norm`` say how the fit ended.
    """

    hidden_weights: np.ndarray
    hidden_bias: np.ndarray
    output_weights: np.ndarray
    iterations: int
    gradient_norm: float

    def features(self, x: np.ndarray) -> np.ndarray:
        """Hidden activations with a constant column, float64 (n, width + 1)."""
        h = np.maximum(np.asarray(x, dtype=np.float64) @ self.hidden_weights + self.hidden_bias, 0.0)
        return np.hstack([h, np.ones((len(h), 1))])

    def logits(self, x: np.ndarray) -> np.ndarray:
        """Logits for features x, float64 (n, classes)."""
        return self.features(x) @ self.output_weights


def _newton_output_layer(features: np.ndarray, labels: np.ndarray, n_classes: int, l2: float,
                         tol: float, max_iter: int) -> tuple[np.ndarray, int, float]:
    """Minimise mean CE(features @ V, labels) + l2/2 ‖V‖² by damped Newton steps (Armijo)."""
    n, d = features.shape
    onehot = np.eye(n_classes)[labels]

    def objective(v: np.ndarray) -> float:
        z = features @ v
        return float(-np.mean((log_softmax(z, axis=1) * onehot).sum(axis=1)) + 0.5 * l2 * (v * v).sum())

    v = np.zeros((d, n_classes))
    gradient_norm = np.inf
    for iteration in range(max_iter + 1):
        p = softmax(features @ v, axis=1)
        grad = features.T @ (p - onehot) / n + l2 * v
        gradient_norm = float(np.abs(grad).max())
        if gradient_norm < tol or iteration == max_iter:
            break
        # Hessian blocks H[k, l] = Fᵀ diag(p_k (δ_kl − p_l)) F / n + l2 I, one matrix product each
        hessian = np.empty((n_classes, d, n_classes, d))
        for k in range(n_classes):
            for m in range(k, n_classes):
                w = p[:, k] * ((k == m) - p[:, m]) / n
                hessian[k, :, m, :] = features.T @ (w[:, None] * features)
                hessian[m, :, k, :] = hessian[k, :, m, :]
        hessian = hessian.reshape(n_classes * d, n_classes * d) + l2 * np.eye(n_classes * d)
        step = np.linalg.solve(hessian, grad.T.reshape(-1)).reshape(n_classes, d).T
        f0, slope, t = objective(v), float((grad * step).sum()), 1.0
        while objective(v - t * step) > f0 - 1e-4 * t * slope and t > 1e-10:
            t *= 0.5
        v = v - t * step
    return v, iteration, gradient_norm


def fit_overconfident_classifier(x: np.ndarray, y: np.ndarray, seed: int, width: int = 256,
                                 scale: float = 3.0, l2: float = 1e-5, tol: float = 1e-12,
                                 max_iter: int = 100) -> RandomFeatureClassifier:
    """Random features of the inputs (weights ~ N(0, scale²), biases ~ U(−scale, scale)), then the
    unique output layer that nearly memorises the training set (weak L2 penalty ``l2``)."""
    if width < 1 or not np.isfinite(scale) or scale <= 0 or not np.isfinite(l2) or l2 <= 0:
        raise ValueError(f"need width ≥ 1, scale > 0 and l2 > 0, got {width}, {scale}, {l2}")
    rng = np.random.default_rng(seed)
    weights = scale * rng.standard_normal((np.asarray(x).shape[1], width))
    bias = scale * rng.uniform(-1.0, 1.0, width)
    model = RandomFeatureClassifier(weights, bias, np.zeros((width + 1, len(CLASS_MEANS))), 0, np.inf)
    v, iterations, gradient_norm = _newton_output_layer(
        model.features(x), np.asarray(y), len(CLASS_MEANS), l2, tol, max_iter)
    if gradient_norm >= tol:
        raise RuntimeError(f"the output-layer fit did not converge in {max_iter} Newton steps "
                           f"(gradient {gradient_norm:.1e} ≥ {tol:.0e})")
    model.output_weights, model.iterations, model.gradient_norm = v, iterations, gradient_norm
    return model
