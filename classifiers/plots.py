"""Figures: the EM training curves (paper Fig. 12) and confusion matrices."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _pyplot():
    """matplotlib's pyplot on the file-only Agg backend, imported when a figure is drawn (~0.5 s)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_training_curves(history: dict[str, np.ndarray], frames: dict[str, int], path: Path) -> None:
    """Log-likelihood per frame against EM iteration for every class model (paper Fig. 12).

    Parameters
    ----------
    history : dict of str to numpy.ndarray, shape (n_iterations,)
        Total training log-likelihood (nats) after each EM iteration of the kept restart.
    frames : dict of str to int
        Number of training frames per class, to show nats per frame.
    path : Path
        PNG file to write.
    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for label, curve in history.items():
        ax.plot(np.arange(1, len(curve) + 1), np.asarray(curve) / frames[label], marker=".", label=label)
    ax.set_xlabel("EM iteration")
    ax.set_ylabel("log-likelihood per frame (nats)")
    ax.set_title("HMM training curves")
    ax.grid(True, alpha=0.3)
    ax.legend(ncol=2, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_confusion(matrix: np.ndarray, rows: list[str], columns: list[str], title: str, path: Path) -> None:
    """Confusion matrix as a PNG: counts, rows true class, columns answer."""
    plt = _pyplot()
    matrix = np.asarray(matrix)
    fig, ax = plt.subplots(figsize=(1 + 0.7 * len(columns), 1 + 0.6 * len(rows)))
    ax.imshow(matrix / np.maximum(matrix.sum(axis=1, keepdims=True), 1), cmap="Blues", vmin=0, vmax=1)
    for i in range(len(rows)):
        for j in range(len(columns)):
            if matrix[i, j]:
                ax.text(j, i, str(int(matrix[i, j])), ha="center", va="center", fontsize=8)
    ax.set_xticks(range(len(columns)), columns, rotation=45, ha="right")
    ax.set_yticks(range(len(rows)), rows)
    ax.set_xlabel("answer")
    ax.set_ylabel("true class")
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
