"""Plots (matplotlib, PNG). Each ``add_*(sol, ax) -> ax`` draws one panel of a solution on a given
axes and returns it (``add_elements`` takes an array of axes); ``plot_solution`` writes the
standard set for a solution into a directory."""

from .figures import (
    add_controls,
    add_controls_inertial,
    add_convergence,
    add_elements,
    add_objective_history,
    add_throttle,
    add_trajectory_3d,
    add_trajectory_xy,
    add_trajectory_xz,
    element_panel_count,
    has_throttle,
    plot_solution,
    revolutions_axis_functions,
)

__all__ = ["add_controls", "add_controls_inertial", "add_convergence", "add_elements", "add_objective_history",
           "add_throttle", "add_trajectory_3d", "add_trajectory_xy", "add_trajectory_xz", "element_panel_count",
           "has_throttle", "plot_solution", "revolutions_axis_functions"]
