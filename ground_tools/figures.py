"""The response figure shared by the tools: a response panel over its control-signal panel."""

from __future__ import annotations

from pathlib import Path


def response_axes(title: str, ylabel: str, ulabel: str, xlabel: str):
    """A figure with the response (top, 3/5) over the control signal (bottom, 2/5)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, au) = plt.subplots(2, 1, sharex=True, figsize=(10, 6.5),
                                 gridspec_kw={"height_ratios": [3, 2]})
    ax.set_title(title)
    ax.set_ylabel(ylabel)
    au.set_ylabel(ulabel)
    au.set_xlabel(xlabel)
    return fig, ax, au


def save(fig, ax, au, path: Path) -> Path:
    """Grids, the response legend, tight layout; write the PNG and free the figure."""
    import matplotlib.pyplot as plt

    ax.grid(alpha=0.3)
    au.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
