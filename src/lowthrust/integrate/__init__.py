"""Numerics that know nothing of optimisation: RK tableaus, fixed-step flight, adaptive DOP853 in JAX,
SciPy's DOP853 as the reference."""

from .adaptive import AdaptiveInfo, integrate_adaptive, integrate_adaptive_info, integrate_adaptive_nodes
from .fixed import dense_segments, fly_segments, integrate_fixed, rk_step
from .reference import IntegrationError, fly_reference
from .tableau import RK4, RK8, TABLEAUS, Tableau

__all__ = ["RK4", "RK8", "TABLEAUS", "AdaptiveInfo", "IntegrationError", "Tableau", "dense_segments",
           "fly_reference", "fly_segments", "integrate_adaptive", "integrate_adaptive_info",
           "integrate_adaptive_nodes", "integrate_fixed", "rk_step"]
