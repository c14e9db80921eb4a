"""Plots (matplotlib, PNG). Each ``add_*`` takes a solution and an axes and returns the axes;
``plot_solution`` writes the standard set for a solution into a directory."""

from .figures import (add_controls, add_convergence, add_elements, add_trajectory_xy,
                      add_trajectory_xz, plot_solution)

__all__ = ["add_controls", "add_convergence", "add_elements", "add_trajectory_xy",
           "add_trajectory_xz", "plot_solution"]
