"""Figures of a quaternion-model solution in the spirit of paper 000's Figures 1-2.

``plot_quaternion(sol, out)`` writes ``<prefix>_figure.png`` (a: r, b: v1, c: c, d: e, e: the four
quaternion components, f: p1, p2, p3 and |p| against time), ``<prefix>_hamiltonian.png`` (H along
the solution, when the solution carries it) and, for a free-duration scan, ``<prefix>_scan.png``
(J(T), H(T) and -dJ/dT). Each ``add_*`` takes the solution and axes and returns the axes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._jax import float64
from . import canvas


def _tlabel(sol):
    """The time axis in the model's unit T = R/V (with hours when the file gives the scale)."""
    from .figures import _time_unit_label

    return _time_unit_label(sol)


def _series(sol):
    t = np.asarray(sol.trajectory["s"], float)
    x = np.asarray(sol.trajectory["states"], float)
    r, v1, c = x[:, 0], x[:, 1], x[:, 2]
    e = np.sqrt(np.maximum(0.0, 1 + c**2 * (v1**2 + c**2 / r**2 - 2 / r)))
    return t, x, e


def add_orbit_shape(sol, axes):
    """Panels a-d: r, v1, c, e against time."""
    t, x, e = _series(sol)
    for ax, y, name in zip(axes, (x[:, 0], x[:, 1], x[:, 2], e), ("r [R]", "v1 [V]", "c [C = R V]", "e [1]")):
        ax.plot(t, y, lw=1.0)
        ax.set_ylabel(name)
        ax.set_xlabel(_tlabel(sol))
        ax.grid(alpha=0.3)
    return axes


def add_quaternion(sol, ax):
    """Panel e: Lambda0..Lambda3 against time."""
    t, x, _ = _series(sol)
    for j in range(4):
        ax.plot(t, x[:, 4 + j], lw=1.0, label=f"Λ{j}")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel(_tlabel(sol))
    ax.set_ylabel("Λ [1]")
    ax.legend(loc="best", fontsize="small", ncol=2)
    ax.grid(alpha=0.3)
    return ax


def add_thrust(sol, ax):
    """Panel f: p1, p2, p3 and |p| against time (the control samples of the solution file)."""
    t = np.asarray(sol.control["nodes"], float)
    u = np.asarray(sol.control["values"], float)
    if sol.control["kind"] == "piecewise_constant":
        t = np.repeat(t, 2)[1:-1]
        u = np.repeat(u, 2, axis=0)
    for j, name in enumerate(("p1", "p2", "p3")):
        ax.plot(t, u[:, j], lw=1.0, label=name)
    ax.plot(t, np.linalg.norm(u, axis=1), "k--", lw=1.0, label="|p|")
    ax.set_xlabel(_tlabel(sol))
    ax.set_ylabel("p (units of p_max)")
    ax.legend(loc="best", fontsize="small", ncol=2)
    ax.grid(alpha=0.3)
    return ax


def add_hamiltonian(sol, ax):
    """H along the solution: constant on an extremal (autonomous system); its spread is printed."""
    t = np.asarray(sol.trajectory["s"], float)
    H = np.asarray(sol.trajectory["hamiltonian"], float)
    ax.plot(t, H - H[0], lw=1.0)
    ax.set_xlabel(_tlabel(sol))
    ax.set_ylabel(f"H(t) - H(0),  H(0) = {H[0]:.10g}")
    ax.set_title(f"Hamiltonian along the extremal (spread {np.max(H) - np.min(H):.1e})")
    ax.grid(alpha=0.3)
    return ax


def add_duration_scan(sol, axes):
    """J(T) and H(T) along each family of the free-duration scan, with -dJ/dT by differences."""
    ax_j, ax_h = axes
    for fam in sol.extra["duration_scan"]:
        T = np.asarray(fam["T"])
        lab = f"family {fam['family']} ({fam['end_sign']})"
        ax_j.plot(T, fam["J"], "o-", ms=3, label=lab)
        ax_h.plot(T, fam["H"], "o-", ms=3, label=f"H(T), {lab}")
        ax_h.plot(T, -np.asarray(fam["dJdT_differences"]), "x:", label=f"-dJ/dT, {lab}")
    ax_h.axhline(0.0, color="k", lw=0.8)
    ax_j.set_xlabel("duration T [T = R/V]")
    ax_j.set_ylabel("J(T) [p_max^2 T]")
    ax_h.set_xlabel("duration T [T = R/V]")
    ax_h.set_ylabel("H(T)")
    ax_h.set_title("a stationary duration needs H(T) = 0")
    for ax in axes:
        ax.legend(loc="best", fontsize="small")
        ax.grid(alpha=0.3)
    return axes


@float64
def plot_quaternion(sol, out, prefix="solution") -> list[Path]:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    fig, ax = canvas.subplots(3, 2, figsize=(10, 10))
    add_orbit_shape(sol, [ax[0, 0], ax[0, 1], ax[1, 0], ax[1, 1]])
    add_quaternion(sol, ax[2, 0])
    add_thrust(sol, ax[2, 1])
    for a, letter in zip(ax.flat, "abcdef"):
        a.set_title(f"{letter}", loc="left")
    J = sol.objective["value"]
    fig.suptitle(f"{sol.problem.get('name', sol.model)}\nT = {sol.independent['end']:.6f}, J = {J:.10g}",
                 fontsize="medium")
    fig.tight_layout()
    paths.append(_save(fig, out / f"{prefix}_figure.png"))
    if sol.trajectory.get("hamiltonian"):
        fig, ax = canvas.subplots(figsize=(7, 4))
        add_hamiltonian(sol, ax)
        fig.tight_layout()
        paths.append(_save(fig, out / f"{prefix}_hamiltonian.png"))
    if sol.extra.get("duration_scan"):
        fig, ax = canvas.subplots(1, 2, figsize=(11, 4.5))
        add_duration_scan(sol, ax)
        fig.tight_layout()
        paths.append(_save(fig, out / f"{prefix}_scan.png"))
    return paths


def _save(fig, path):
    fig.savefig(path, dpi=110)
    return path


__all__ = ["add_duration_scan", "add_hamiltonian", "add_orbit_shape", "add_quaternion", "add_thrust",
           "plot_quaternion"]
