"""The pieces of a sampled control (``"kind": "samples"``, SCHEMA.md): where each is interpolated
on its own.

A node repeated marks a jump (a bang-bang switch): the value at its first occurrence ends the
piece before it, the second starts the piece after. `sample_pieces` is the one reading of that
rule, for the re-flight and the export alike, and it accepts what real extremals produce: a node
repeated three times (an arc of zero length between two switches at one time), and a node a
rounding error *before* the previous one at a switch (two switch times that cross by an ulp).
Every step that does not increase the independent variable cuts the samples there; every piece
returned is strictly increasing, so any interpolant takes it.
"""

from __future__ import annotations

import numpy as np


def sample_pieces(nodes, values) -> list[tuple[np.ndarray, np.ndarray]]:
    """``[(x, y)]``: the pieces of the samples ``values`` at ``nodes`` (module docstring), each
    with ``x`` strictly increasing and at least two samples (a one-sample piece spans nothing and
    is left out)."""
    nodes = np.asarray(nodes, float)
    values = np.asarray(values, float).reshape(len(nodes), -1)
    cuts = [0, *(i + 1 for i in np.flatnonzero(np.diff(nodes) <= 0)), len(nodes)]
    out = []
    for lo, hi in zip(cuts[:-1], cuts[1:]):
        x, y = nodes[lo:hi], values[lo:hi]
        if len(x) >= 2:
            out.append((x, y))
    return out


__all__ = ["sample_pieces"]
