"""Butcher tableaus as data that check their own invariants.

``RK4`` is the classical method (paper 000 integrates with it). ``RK8`` is the 12-stage,
8th-order formula of Dormand & Prince's DOP853 (Hairer, Nørsett & Wanner), used here with fixed
steps so that its derivatives are exactly those of the map flown. Its coefficients are read from
SciPy's own table (``scipy.integrate._ivp.dop853_coefficients``) instead of being typed again.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate._ivp import dop853_coefficients as _dop


@dataclass(frozen=True)
class Tableau:
    name: str
    order: int
    a: np.ndarray  # (s, s), strictly lower triangular
    b: np.ndarray  # (s,)
    c: np.ndarray  # (s,)

    def __post_init__(self):
        s = len(self.b)
        if self.a.shape != (s, s) or self.c.shape != (s,):
            raise ValueError(f"tableau {self.name}: shapes {self.a.shape}, {self.b.shape}, {self.c.shape}")
        if np.any(np.triu(self.a) != 0):
            raise ValueError(f"tableau {self.name}: not explicit")
        if abs(self.b.sum() - 1.0) > 1e-14:
            raise ValueError(f"tableau {self.name}: weights sum to {self.b.sum()}")
        if np.max(np.abs(self.a.sum(axis=1) - self.c)) > 1e-13:
            raise ValueError(f"tableau {self.name}: row sums differ from c")

    @property
    def stages(self) -> int:
        return len(self.b)


RK4 = Tableau(
    name="rk4",
    order=4,
    a=np.array([[0, 0, 0, 0], [0.5, 0, 0, 0], [0, 0.5, 0, 0], [0, 0, 1.0, 0]], float),
    b=np.array([1 / 6, 1 / 3, 1 / 3, 1 / 6]),
    c=np.array([0, 0.5, 0.5, 1.0]),
)

_S = _dop.N_STAGES
RK8 = Tableau(
    name="rk8",
    order=8,
    a=np.array(_dop.A[:_S, :_S], float),
    b=np.array(_dop.B, float),
    c=np.array(_dop.C[:_S], float),
)

TABLEAUS = {t.name: t for t in (RK4, RK8)}
