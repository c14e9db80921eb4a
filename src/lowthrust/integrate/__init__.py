"""Numerics that know nothing of optimisation: RK tableaus, fixed-step flight, DOP853 reference."""

from .fixed import dense_segments, fly_segments, integrate_fixed, rk_step
from .reference import IntegrationError, fly_reference
from .tableau import RK4, RK8, TABLEAUS, Tableau

__all__ = ["RK4", "RK8", "TABLEAUS", "IntegrationError", "Tableau", "dense_segments",
           "fly_reference", "fly_segments", "integrate_fixed", "rk_step"]
