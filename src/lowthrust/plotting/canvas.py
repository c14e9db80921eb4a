"""Figures drawn straight to files, outside pyplot.

lowthrust's plots are `matplotlib.figure.Figure` objects that pyplot never sees: drawing them
neither selects a backend nor registers a figure, so a notebook's own inline plots, its backend
and ``plt.show()`` are as the user left them (no ``matplotlib.use`` anywhere in lowthrust). A
figure is saved with ``fig.savefig`` (which picks the Agg canvas for PNG itself) and freed when it
goes out of scope.
"""

from __future__ import annotations

from matplotlib.figure import Figure


def subplots(nrows: int = 1, ncols: int = 1, *, figsize=(7.0, 4.5), layout=None, **kwargs):
    """``(fig, axes)`` as `matplotlib.pyplot.subplots`, without pyplot."""
    fig = Figure(figsize=figsize, layout=layout)
    return fig, fig.subplots(nrows, ncols, **kwargs)


def figure(*, figsize=(7.0, 4.5), layout=None) -> Figure:
    """An empty figure (for axes added by hand, e.g. a 3-D projection), without pyplot."""
    return Figure(figsize=figsize, layout=layout)
