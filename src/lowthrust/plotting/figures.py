"""Standard figures of a solution: trajectory (XY, XZ in 3-D), controls, elements, convergence."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..models.conversions import mee_to_cartesian, quaternion_state_to_cartesian  # noqa: E402

_INDEP_LABEL = {"t": "time", "l": "true longitude l [rad]"}


def _time_axis(sol):
    """(values, label) of elapsed time along the dense trajectory, in the model's natural unit."""
    s = np.asarray(sol.trajectory["s"])
    y = np.asarray(sol.trajectory["states"])
    if sol.model == "mee_longitude":
        return y[:, 5] / 3600.0, "time [h]"
    if sol.model == "mee_time":
        return s / 3600.0, "time [h]"
    unit = "time [year/2π]" if sol.model in ("polar_power", "solar_sail") else "time [T units]"
    return s, unit


def _cartesian(sol):
    y = np.asarray(sol.trajectory["states"])
    s = np.asarray(sol.trajectory["s"])
    if sol.model in ("polar_power", "solar_sail"):
        r, phi = y[:, 2], y[:, 3]
        return np.column_stack([r * np.cos(phi), r * np.sin(phi), 0 * r]), "AU"
    if sol.model == "mee_longitude":
        mu = sol.constants["mu"]
        pts = [mee_to_cartesian(*row[:5], l, mu)[0] for row, l in zip(y, s)]
        return np.array(pts) / 1e6, "1000 km"
    if sol.model == "mee_time":
        mu = sol.constants["mu"]
        pts = [mee_to_cartesian(*row[:6], mu)[0] for row in y]
        return np.array(pts) / 1e6, "1000 km"
    pts = [quaternion_state_to_cartesian(row)[0] for row in y]
    return np.array(pts), "R"


def add_trajectory_xy(sol, ax):
    xyz, unit = _cartesian(sol)
    ax.plot(xyz[:, 0], xyz[:, 1], lw=0.8, label="trajectory")
    ax.plot(xyz[0, 0], xyz[0, 1], "go", label="start")
    ax.plot(xyz[-1, 0], xyz[-1, 1], "rs", label="end")
    ax.plot(0, 0, "k*", ms=8, label="central body")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(f"x [{unit}]")
    ax.set_ylabel(f"y [{unit}]")
    ax.set_title("Trajectory, XY projection")
    ax.legend(loc="best", fontsize="small")
    return ax


def add_trajectory_xz(sol, ax):
    xyz, unit = _cartesian(sol)
    ax.plot(xyz[:, 0], xyz[:, 2], lw=0.8, label="trajectory")
    ax.plot(xyz[0, 0], xyz[0, 2], "go", label="start")
    ax.plot(xyz[-1, 0], xyz[-1, 2], "rs", label="end")
    ax.set_xlabel(f"x [{unit}]")
    ax.set_ylabel(f"z [{unit}]")
    ax.set_title("Trajectory, XZ projection")
    ax.legend(loc="best", fontsize="small")
    return ax


def add_controls(sol, ax):
    nodes = np.asarray(sol.control["nodes"])
    vals = np.asarray(sol.control["values"]).reshape(len(sol.control["values"]), -1)
    for j, name in enumerate(sol.control_names):
        if sol.control["kind"] == "piecewise_constant":
            ax.step(nodes, np.append(vals[:, j], vals[-1, j]), where="post", label=name)
        else:
            ax.plot(nodes, vals[:, j], label=name)
    if sol.model == "quaternion":
        ax.plot(nodes[: len(vals)] if sol.control["kind"] == "samples" else nodes[:-1],
                np.linalg.norm(vals, axis=1), "k--", lw=0.8, label="|p|")
    ax.set_xlabel(_INDEP_LABEL.get(sol.independent["name"], "s"))
    unit = {"polar_power": "acceleration [solar g at 1 AU]", "quaternion": "p / p_max"}.get(sol.model, "angle [rad]")
    ax.set_ylabel(unit)
    ax.set_title("Control")
    ax.legend(loc="best", fontsize="small")
    ax.grid(alpha=0.3)
    return ax


def add_elements(sol, axes):
    """One panel per state (and e for the quaternion model) against time."""
    t, tlabel = _time_axis(sol)
    y = np.asarray(sol.trajectory["states"])
    names = list(sol.state_names)
    series = [(n, y[:, i]) for i, n in enumerate(names)]
    if sol.model == "quaternion":
        r, v1, c = y[:, 0], y[:, 1], y[:, 2]
        series.insert(4, ("e", np.sqrt(np.maximum(0, 1 + c**2 * (v1**2 + c**2 / r**2 - 2 / r)))))
    if sol.model.startswith("mee"):
        series = [(n, v / 1e3 if n == "p" else v) for n, v in series if n not in ("t", "l")]
        series = [("p [km]" if n == "p" else n, v) for n, v in series]
        series.append(("e", np.hypot(y[:, 1], y[:, 2])))
    for ax, (n, v) in zip(np.ravel(axes), series):
        ax.plot(t, v, lw=0.9)
        ax.set_ylabel(n)
        ax.set_xlabel(tlabel)
        ax.grid(alpha=0.3)
    for ax in np.ravel(axes)[len(series):]:
        ax.set_visible(False)
    return axes


def add_convergence(sol, ax):
    h = sol.history
    it = [r["iteration"] for r in h]
    ax.semilogy(it, [max(abs(r.get("worst_constraint", 0.0)), 1e-16) for r in h], label="worst constraint")
    if h and "box" in h[0]:
        ax.semilogy(it, [r["box"] for r in h], label="box size (relative)")
    ax2 = ax.twinx()
    ax2.plot(it, [r["objective"] for r in h], "k-", lw=0.8, label="objective")
    ax2.set_ylabel(f"objective ({sol.objective['name']})")
    ax.set_xlabel("iteration")
    ax.set_ylabel("constraint / box")
    ax.set_title(f"Convergence ({sol.method})")
    ax.legend(loc="upper right", fontsize="small")
    ax.grid(alpha=0.3)
    return ax


def plot_solution(sol, out, prefix="solution") -> list[Path]:
    """Write trajectory, controls, elements (and convergence if there is a history) PNGs."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    title = sol.problem.get("name", sol.model)
    written = []
    three_d = sol.model in ("mee_time", "mee_longitude", "quaternion")
    fig, axs = plt.subplots(1, 2 if three_d else 1, figsize=(12 if three_d else 6.5, 6), squeeze=False)
    add_trajectory_xy(sol, axs[0, 0])
    if three_d:
        add_trajectory_xz(sol, axs[0, 1])
    fig.suptitle(title)
    written.append(_save(fig, out / f"{prefix}_trajectory.png"))
    fig, ax = plt.subplots(figsize=(9, 4.5))
    add_controls(sol, ax)
    fig.suptitle(title)
    written.append(_save(fig, out / f"{prefix}_controls.png"))
    n = len(sol.state_names) + 1
    cols = 3
    fig, axs = plt.subplots((n + cols - 1) // cols, cols, figsize=(13, 3 * ((n + cols - 1) // cols)), squeeze=False)
    add_elements(sol, axs)
    fig.suptitle(title + ": state along the trajectory")
    written.append(_save(fig, out / f"{prefix}_elements.png"))
    if sol.history:
        fig, ax = plt.subplots(figsize=(8, 4.5))
        add_convergence(sol, ax)
        fig.suptitle(title)
        written.append(_save(fig, out / f"{prefix}_convergence.png"))
    return written


def _save(fig, path):
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
