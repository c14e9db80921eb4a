"""From a shooting result to a `Solution`: dense control samples, trajectory, costates.

The control is written as ``{"kind": "samples"}`` on a grid of the independent variable refined
by bisection until the cubic spline through the samples reproduces the exact control law at every
interval midpoint to ``control_tolerance`` (relative to ``max(1, max |u|)``); see `choose_samples`. Angles listed
in ``angle_controls`` are unwrapped (no 2 pi jumps between samples).

The states at the nodes are obtained by integrating node interval by node interval with one
compiled function over fixed-size chunks of nodes (any grid size, one compilation).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
from scipy.interpolate import CubicSpline

from ..flight import target_names, target_residuals
from ..solution import Solution, status_of
from ..solution.build import free_parameters, problem_record, targets_of

#: nodes per call of the jitted sampler (256 sampled the sail 25 % faster, but a 6-revolution LEO
#: extremal then ended integration_failed at 56,101 samples, where 64 gives 28,282, converged)
CHUNK = 64
#: rows of the stored trajectory (states, costates, H) at most: every k-th control sample, the
#: first, the last and both sides of every jump. The control samples themselves are all written
#: (the verifiers fly them); the trajectory is for plots and exports, which fly between its rows
#: through the control (lowthrust.export.series). Sizes measured in docs/export.md.
TRAJECTORY_POINTS = 2000


def trajectory_rows(s, cap=TRAJECTORY_POINTS) -> np.ndarray:
    """Indices of the rows of ``s`` (a grid that may repeat a node at a jump) kept in the file."""
    n = len(s)
    if n <= cap:
        return np.arange(n)
    stride = -(-n // cap)
    keep = np.zeros(n, bool)
    keep[::stride] = True
    keep[-1] = True
    jump = np.flatnonzero(np.diff(s) == 0)
    keep[jump] = keep[jump + 1] = True
    return np.flatnonzero(keep)


@functools.lru_cache(maxsize=64)
def _chunk_sampler(bp):
    def run(z0, nodes, lam0):
        zs, status = bp.integrator.nodes(bp.flow(lam0), z0, nodes)
        n = bp.n
        us = jax.vmap(lambda s, x, lm: bp.control_law(s, x, lm, bp.k))(nodes, zs[:, :n], zs[:, n:2 * n])
        Hs = jax.vmap(bp.hamiltonian(lam0))(nodes, zs[:, :n], zs[:, n:2 * n], us)
        return zs, us, Hs, status

    return jax.jit(run)


def sample_extremal(bp, z, nodes):
    """``(zs, us, Hs, ok)`` at ``nodes`` (scaled variables of ``bp``), chunk by chunk."""
    lam, s_f, lam0, nu = bp.split(jnp.asarray(z))
    run = _chunk_sampler(bp)
    nodes = np.asarray(nodes, float)
    z0 = np.asarray(bp.initial(lam))
    lam0 = np.asarray(lam0, float)
    Z, U, H = [z0[None, :]], [], []
    ok = True
    i = 0
    while i < len(nodes) - 1:
        chunk = nodes[i:i + CHUNK + 1]
        pad = np.concatenate([chunk, np.full(CHUNK + 1 - len(chunk), chunk[-1])])
        # NumPy straight into the jitted sampler: a jnp.asarray per argument is an eager dispatch
        zs, us, hs, status = run(Z[-1][-1], pad, lam0)
        zs, us, hs = np.asarray(zs), np.asarray(us), np.asarray(hs)
        ok = ok and int(status) == 0
        m = len(chunk)
        if i == 0:
            U.append(us[:1])
            H.append(hs[:1])
        Z.append(zs[1:m])
        U.append(us[1:m])
        H.append(hs[1:m])
        i += m - 1
    return np.concatenate(Z), np.concatenate(U), np.concatenate(H), ok


def _unwrap(U, angles):
    U = U.copy()
    for j in angles:
        U[:, j] = np.unwrap(U[:, j])
    return U


def choose_samples(bp, z, s_f, *, tol=1e-10, n0=64, n_max=2 ** 16, angle_controls=()):
    """Grid (scaled independent variable) on which cubic interpolation of the control is within
    ``tol`` (relative to ``max(1, max |u|)``) at every interval midpoint; returns
    ``(nodes, zs, us, Hs, ok, checked_error)``.

    Starts uniform with ``n0`` intervals and bisects the intervals whose midpoint error exceeds
    ``tol / 2`` (cubic interpolation error falls by 16 per bisection), until none does or the
    grid would exceed ``n_max`` nodes."""
    s0 = float(bp.s0)
    nodes = np.linspace(s0, float(s_f), n0 + 1)
    rounds = 0
    while True:
        mids = 0.5 * (nodes[:-1] + nodes[1:])
        both = np.empty(2 * len(nodes) - 1)
        both[0::2], both[1::2] = nodes, mids
        zs, us, hs, ok = sample_extremal(bp, z, both)
        us = _unwrap(us, angle_controls)
        if not ok:
            return both, zs, us, hs, False, np.inf
        scale = max(1.0, float(np.max(np.abs(us))))
        spline = CubicSpline(nodes, us[0::2], axis=0)
        e = np.max(np.abs(spline(mids) - us[1::2]).reshape(len(mids), -1), axis=1) / scale
        # an interval narrower than 1e-10 of the range is a jump of the control, not an arc to
        # resolve: narrowing it further gains nothing and steps the flight down to the rounding unit
        # (the integrator's step underflows: a 6-revolution LEO extremal ended integration_failed)
        bad = (e > 0.5 * tol) & (np.diff(nodes) > 1e-10 * abs(float(s_f) - s0))
        room = n_max - len(nodes)
        if not np.any(bad) or room < 1:
            keep = np.ones(len(both), bool)
            keep[1::2] = bad  # midpoints already computed are kept where they were needed
            return both[keep], zs[keep], us[keep], hs[keep], ok, float(np.max(e))
        # each bad interval split into as many parts as its error asks for at once (the cubic's
        # error falls as h^4: k parts for e / (tol / 10) = k^4, a margin below the tol / 2 asked at
        # the midpoints, as halving gave; at least 2, at most 8), not halved
        # round after round: every round flies the whole extremal again (power-limited T = 1.741:
        # 12 rounds of bisection, 0.1 s; the direct method's whole solve takes 0.1 s)
        # From the third round on every bad interval is split in 8: what is still bad then is no
        # smooth arc but a corner or a jump of the control (the sail's cone angle flips from +pi/2
        # to -pi/2 where lam_vphi changes sign with lam_vr < 0), which only narrowing locates; at
        # 2 parts a round that took 17 rounds of whole flights (sail: 0.14 s).
        rounds += 1
        idx = np.flatnonzero(bad)
        parts = np.clip(np.ceil((e[idx] / (0.1 * tol)) ** 0.25), 2 if rounds < 3 else 8, 8).astype(int)
        if int(np.sum(parts - 1)) > room:
            # the last nodes the cap allows go where the error is: each interval split into
            # ``(e / theta)^(1/4)`` parts, ``theta`` the smallest error level the room pays for. Why: a
            # 107-revolution LEO raise with a 20 deg plane change (5 N) spent its 2^16 nodes on the
            # smooth arcs at 1e-10, while near the nodes of its late revolutions the thrust, almost
            # normal to the plane, turns over in ~40 s (its in-plane part ~0.05): ~8 samples a turn,
            # an interpolation error of 0.26 there, a re-flown terminal miss of 1.1e-5 (auto's bar 1e-6)
            parts = _parts_within(e[idx], room)
            idx, parts = idx[parts > 1], parts[parts > 1]
        left, width = nodes[:-1][idx], np.diff(nodes)[idx]
        new = [lo + w * np.arange(1, k) / k for lo, w, k in zip(left, width, parts)]
        nodes = np.sort(np.concatenate([nodes, *new]))


def _parts_within(e, room: int, most: int = 64) -> np.ndarray:
    """Parts ``k = ceil((e / theta)^(1/4))`` (1 to ``most``) for intervals of cubic interpolation error
    ``e`` (it falls as the fourth power of the spacing), ``theta`` the smallest level for which the
    new nodes, ``sum(k - 1)``, fit in ``room``; the worst interval gets at least 2."""
    e = np.maximum(np.asarray(e, float), 1e-300)

    def parts(log_theta):
        return np.clip(np.ceil(np.exp(0.25 * (np.log(e) - log_theta)) - 1e-12), 1, most).astype(int)

    hi = float(np.log(np.max(e)))  # every k = 1: nothing new
    lo = hi - 4.0 * np.log(room + 1.0) - 1.0  # the worst alone takes more than the room
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if int(np.sum(parts(mid) - 1)) <= room:
            hi = mid
        else:
            lo = mid
    k = parts(hi)
    k[np.argmax(e)] = max(2, int(k[np.argmax(e)]))
    return k


def build_solution(problem, bp, result, *, state_scale=None, s_scale=1.0, objective_scale=1.0, control_tol=1e-10,
                   n_max=2 ** 16, angle_controls=(), message="", extra=None, wall_time=0.0, n0=64) -> Solution:
    """A `Solution` for ``problem`` from the shooting ``result`` of ``bp`` (scaled by ``state_scale``,
    ``s_scale``: physical = scale * scaled)."""
    model = problem.model
    n = model.n_state
    D = np.ones(n) if state_scale is None else np.asarray(state_scale, float)
    z = np.asarray(result.z, float)
    lam, s_f, lam0, nu = bp.split(jnp.asarray(z))
    s_f = float(s_f)
    nodes, zs, us, hs, ok, err = choose_samples(bp, z, s_f, tol=control_tol, n0=n0, n_max=n_max,
                                                angle_controls=angle_controls)
    xs = zs[:, :n] * D
    s_phys = nodes * s_scale
    s_phys[0] = problem.s0
    xf = xs[-1]
    k = jnp.asarray(problem.k)
    res = np.asarray(target_residuals(problem, jnp.asarray(xf), k, s_phys[-1]))
    objective = problem.objective
    J = float(zs[-1, 2 * n]) * objective_scale if objective.running(model) is not None else 0.0
    obj = float(objective.file_value(model, problem.s0, problem.x0, s_phys[-1], xf, J, k))
    total = float(objective.value(model, problem.s0, problem.x0, s_phys[-1], xf, J, k))
    status = result.status if ok else "integration_failed"
    if status == "converged" and err > control_tol:
        message += f" (control samples reach only {err:.1e} interpolation error)"
    free = free_parameters(problem, s_phys[-1], xf)
    if model.independent == "t" and "l" in model.state_names:
        free["final_l"] = float(xf[model.state_names.index("l")])
    targets, derived = targets_of(problem)
    costates0 = np.asarray(bp.normalised_costates(jnp.asarray(z)))
    rows = trajectory_rows(s_phys)
    lam_scale = 1.0 / (-float(lam0)) if bp.normalise else 1.0
    return Solution(
        model=model.name,
        constants=dict(problem.constants),
        independent={"name": model.independent, "start": float(problem.s0), "end": float(s_phys[-1])},
        state_names=list(model.state_names),
        control_names=list(model.control_names),
        initial_state=np.asarray(problem.x0).tolist(),
        final_state=xf.tolist(),
        control={"kind": "samples", "interpolation": "cubic", "nodes": s_phys.tolist(), "values": us.tolist()},
        objective={"name": objective.name, "value": obj},
        targets=targets,
        derived_targets=derived,
        status=status_of(status),
        message=message or result.message,
        method="indirect",
        problem=problem_record(problem),
        iterations=int(result.iterations),
        wall_time=float(wall_time),
        free_parameters=free,
        residuals=dict(zip(target_names(problem), res.tolist())),
        warnings=list(problem.warnings),
        history=list(result.history),
        trajectory={"s": s_phys[rows].tolist(), "states": xs[rows].tolist(),
                    "costates": (zs[rows, n:2 * n] * lam_scale).tolist(),
                    "hamiltonian": (hs[rows] * lam_scale).tolist()},
        extra={"total_cost": total,
               "costates0": costates0.tolist(),
               "costates_units": "of the scaled variables" if state_scale is not None or s_scale != 1.0 else "",
               "state_scale": D.tolist(), "s_scale": float(s_scale),
               "shooting_unknowns": z.tolist(),
               "shooting_residual": np.asarray(result.residual).tolist(),
               "shooting_residual_norm": float(result.residual_norm),
               "shooting_solver": result.solver, "shooting_evaluations": int(result.evaluations),
               "integrator": bp.integrator.describe(),
               "transversality": bp.transversality,
               "lam0": float(lam0),
               "control_samples": int(len(nodes)), "control_interpolation_error": err,
               "trajectory_rows": int(len(rows)),
               "hamiltonian_range": [float(np.min(hs * lam_scale)), float(np.max(hs * lam_scale))],  # all samples
               **(extra or {})},
    )
