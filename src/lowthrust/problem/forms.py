"""Other forms of one problem: the longitude form of a time-independent MEE problem.

On a grid in time, a many-revolution transfer is hard for a direct method: changing an early
control shifts the orbital phase of every later arc against the time grid, so each later control
acts at another point of its orbit and the linearisation holds only in a tiny box (measured on the
3 N GEO transfer in model ``mee`` on a 1800 s grid: the MLM from the Q-law creeps by ~2 s per
iteration, 299 h -> 288 h in 1300 iterations; docs/mlm.md). With the true longitude as the
independent variable the controls stay phase-locked to the orbit. ``[control] grid =
"longitude"`` (the default of model ``mee``) therefore places the nodes at equal steps of true
longitude: the controls are still piecewise constant in time, on nodes ``t(l_k)``, and the
solution is written in the time form (`lowthrust.solution.build.in_time_form`), exactly the
trajectory flown.

`longitude_problem` maps a problem of a model with a ``longitude_form`` (model ``mee`` ->
``mee_l``: state ``(p, ex, ey, ix, iy, t, m)``, ``l`` independent):

- the start ``l0`` = the initial true longitude; the state's ``l`` is replaced by the time ``t0``;
- a target on ``l`` becomes the fixed end; else the end is free (its guess from the time guess,
  or from `time_scale`, at the mean of the initial and target mean motions);
- a fixed final time becomes the terminal condition ``t = T``;
- the step in longitude is the file's time step times the initial orbit's mean motion (one step
  of time on the initial orbit; 15 deg for the GEO transfer's 1800 s); the grid is fixed in ``l``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .spec import FinalSpec, Problem
from .terminal import make_condition


def mean_motion(mu, p, e):
    a = p / (1.0 - e * e)
    return math.sqrt(mu / a**3)


def _orbit_elements(problem):
    """(p0, e0, pT, eT): initial and target semi-latus rectum and eccentricity (target: the
    initial ones where not targeted)."""
    x0 = dict(zip(problem.model.state_names, problem.x0))
    tg = problem.targets
    e0 = math.hypot(x0["ex"], x0["ey"])
    eT = tg["e"] if "e" in tg else math.hypot(tg.get("ex", x0["ex"]), tg.get("ey", x0["ey"]))
    if "p" in tg:
        pT = tg["p"]
    elif "a" in tg:
        pT = tg["a"] * (1 - eT**2)
    else:
        pT = x0["p"]
    return x0["p"], e0, pT, eT


def time_scale(problem: Problem) -> float:
    """A transfer time [s] from the orbits and the thrust, for a free end the file does not guess:
    Edelbaum's circle-to-circle delta-v between the initial and target sizes and inclinations, plus
    a quarter of the sum of the circular speeds per unit change of eccentricity, at the initial
    acceleration (at least one initial period)."""
    k = problem.constants
    mu = k["mu"]
    x0 = dict(zip(problem.model.state_names, problem.x0))
    tg = problem.targets
    p0, e0, pT, eT = _orbit_elements(problem)
    a0, aT = p0 / (1 - e0**2), pT / (1 - eT**2)
    if "a" in tg:
        aT = tg["a"]
    i0 = 2 * math.atan(math.hypot(x0["ix"], x0["iy"]))
    iT = tg["i"] if "i" in tg else 2 * math.atan(math.hypot(tg.get("ix", x0["ix"]), tg.get("iy", x0["iy"])))
    v0, v1 = math.sqrt(mu / a0), math.sqrt(mu / aT)
    dv = math.sqrt(max(v0 * v0 + v1 * v1 - 2 * v0 * v1 * math.cos(0.5 * math.pi * abs(iT - i0)), 0.0))
    dv += 0.25 * (v0 + v1) * abs(eT - e0)
    acc = k["thrust"] / float(problem.model.mass(problem.s0, problem.x0, problem.k))
    return max(dv / acc, 2 * math.pi * math.sqrt(a0**3 / mu))


def _plane_normal(ix, iy):
    # the orbit normal of the equinoctial (ix, iy) = tan(i/2) (cos raan, sin raan)
    d = 1.0 + ix * ix + iy * iy
    return np.array([2.0 * iy, -2.0 * ix, 1.0 - ix * ix - iy * iy]) / d


def remaining_delta_v(problem: Problem, x) -> float:
    """The delta-v [m/s] still needed from the MEE state ``x`` (state names of ``problem``'s model)
    to ``problem``'s orbit targets, for small differences: the circular speeds' difference of the
    sizes (Edelbaum's coplanar term), half the circular speed per unit of eccentricity-vector
    change, and Edelbaum's ``pi/2 v`` per radian of plane change, root-sum-squared. Targets
    other than the orbit's elements (time, mass, longitude) add nothing."""
    mu = problem.constants["mu"]
    st = dict(zip(problem.model.state_names, np.asarray(x, float)))
    tg = problem.targets
    e_vec = np.array([st["ex"], st["ey"]])
    e = float(np.hypot(*e_vec))
    a = st["p"] / (1.0 - e * e)
    v = math.sqrt(mu / a)
    dv_a = dv_e = dv_i = 0.0
    if "ex" in tg or "ey" in tg:
        de = np.hypot(tg.get("ex", st["ex"]) - st["ex"], tg.get("ey", st["ey"]) - st["ey"])
        dv_e = 0.5 * v * float(de)
        eT = float(np.hypot(tg.get("ex", st["ex"]), tg.get("ey", st["ey"])))
    elif "e" in tg:
        dv_e = 0.5 * v * abs(tg["e"] - e)
        eT = tg["e"]
    else:
        eT = e
    aT = tg["a"] if "a" in tg else (tg["p"] / (1.0 - eT * eT) if "p" in tg else None)
    if aT is not None:
        dv_a = abs(v - math.sqrt(mu / aT))
    if "ix" in tg or "iy" in tg:
        n_now = _plane_normal(st["ix"], st["iy"])
        n_T = _plane_normal(tg.get("ix", st["ix"]), tg.get("iy", st["iy"]))
        dv_i = 0.5 * math.pi * v * math.atan2(float(np.linalg.norm(np.cross(n_now, n_T))), float(n_now @ n_T))
    elif "i" in tg:
        dv_i = 0.5 * math.pi * v * abs(tg["i"] - 2.0 * math.atan(math.hypot(st["ix"], st["iy"])))
    return math.sqrt(dv_a**2 + dv_e**2 + dv_i**2)


def longitude_problem(problem: Problem) -> Problem:
    """The longitude form of ``problem`` (module docstring)."""
    model = problem.model
    lm = model.longitude_form
    if lm is None:
        raise ValueError(f"model {model.name} has no longitude form")
    names = model.state_names
    i_l = names.index("l")
    x0 = np.asarray(problem.x0, float)
    l0, t0 = float(x0[i_l]), float(problem.s0)
    y0 = x0.copy()
    y0[i_l] = t0
    mu = problem.constants["mu"]
    p0, e0, pT, eT = _orbit_elements(problem)
    n0, nT = mean_motion(mu, p0, e0), mean_motion(mu, pT, eT)
    n_mean = 0.5 * (n0 + nT)
    conditions = [c for c in problem.conditions if c.quantity != "l"]
    f = problem.final
    if not f.free:
        conditions.append(make_condition("t", f.value))
    targets = problem.targets
    if "l" in targets:
        final = FinalSpec(free=False, value=float(targets["l"]))
    else:
        if f.free:
            t_guess = f.guess if f.guess is not None else t0 + time_scale(problem)
        else:
            t_guess = f.value
        final = FinalSpec(free=True, guess=l0 + n_mean * (t_guess - t0))
    return dataclasses.replace(
        problem, name=f"{problem.name} (longitude form)", model=lm, s0=l0, x0=y0,
        conditions=tuple(conditions), final=final, step=float(problem.step) * n0, grid="fixed")
