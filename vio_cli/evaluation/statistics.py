"""Summary statistics of an error sample (the keys every metric in metrics.json uses)."""

from __future__ import annotations

import numpy as np


def sample_statistics(values: np.ndarray) -> dict:
    """rmse, mean, median, quartiles, min, max, std and count; None for an empty sample."""
    x = np.asarray(values, dtype=float).ravel()
    if x.size == 0:
        return {"num": 0, "rmse": None, "mean": None, "median": None, "q1": None, "q3": None,
                "min": None, "max": None, "std": None}
    q1, med, q3 = np.percentile(x, [25, 50, 75])
    return {"num": int(x.size), "rmse": float(np.sqrt(np.mean(x * x))), "mean": float(np.mean(x)),
            "median": float(med), "q1": float(q1), "q3": float(q3), "min": float(np.min(x)),
            "max": float(np.max(x)), "std": float(np.std(x))}


def gaussian_kl(S_sample: np.ndarray, S_model: np.ndarray) -> float:
    """KL( N(0, S_sample) || N(0, S_model) ): how far a model covariance is from a sampled one
    (0 when equal; about d (d + 1) / (4 N) for a sample of N draws of the model itself)."""
    d = len(S_model)
    M = np.linalg.solve(S_model, S_sample)
    return float(0.5 * (np.trace(M) - d - np.linalg.slogdet(M)[1]))
