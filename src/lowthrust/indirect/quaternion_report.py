"""What the quaternion driver (`quaternion_solve`) and the duration scan (`quaternion_scan`) both
write: the paper's qualitative features checked along an extremal (`feature_rows`), the
`Solution` of an extremal (`to_solution`), and the Solution of a search that found none."""

from __future__ import annotations

import dataclasses
import time

import jax.numpy as jnp
import numpy as np

from ..problem import Problem
from ..solvers import fly_problem
from .output import build_solution
from .quaternion import TIME, WEIGHTED, Extremal, Reorientation, reduce_costates, target_sign

# --------------------------------------------------------------------------------------------
# Along an extremal: the paper's qualitative features


def _extremum_time(t, y, i):
    """Parabolic refinement of a sampled extremum at index i."""
    if 0 < i < len(t) - 1:
        y0, y1, y2 = y[i - 1], y[i], y[i + 1]
        den = y0 - 2 * y1 + y2
        if den != 0:
            return float(t[i] + 0.5 * (y0 - y2) / den * (t[i + 1] - t[i]))
    return float(t[i])


def _interior_extrema(t, y):
    """Times of the local extrema of samples ``y(t)`` strictly inside the interval."""
    d = np.diff(y)
    idx = np.where(np.sign(d[:-1]) * np.sign(d[1:]) < 0)[0] + 1
    return [_extremum_time(t, y, i) for i in idx]


def _sign_changes(t, y):
    idx = np.where(np.sign(y[:-1]) * np.sign(y[1:]) < 0)[0]
    return [float(t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i])) for i in idx]


def feature_rows(problem: Problem, prof: dict) -> list[str]:
    """The paper's qualitative features named in ``[published]``, each "holds" or "differs"."""
    pub = problem.published
    t, c, e = prof["t"], prof["c"], prof["e"]
    T = float(t[-1])
    tol = float(pub.get("feature_time_tolerance", 0.02 * T))
    rows = []

    def at_time(name, what, series, key):
        if key not in pub:
            return
        sgn = series if what == "maximum" else -series
        i = int(np.argmax(sgn[1:-1])) + 1
        tt = _extremum_time(t, sgn, i)
        d = tt - float(pub[key])
        verdict = "holds" if abs(d) <= tol else "differs"
        rows.append(f"{what} of {name} at t = {tt:.6f} ({name} = {series[i]:.6f}); paper t = {pub[key]}: "
                    f"{verdict} (|dt| = {abs(d):.4f}, tolerance {tol:g})")

    at_time("c", "maximum", c, "c_max_time")
    at_time("e", "minimum", e, "e_min_time")
    at_time("e", "maximum", e, "e_max_time")
    at_time("c", "minimum", c, "c_min_time")
    if "near_circular_time" in pub:
        i = int(np.argmin(e))
        tt = _extremum_time(t, -e, i)
        ok = abs(tt - float(pub["near_circular_time"])) <= tol and e[i] <= 0.1
        rows.append(f"near-circular passage: min e = {e[i]:.6f} at t = {tt:.6f}; paper: close to circular at "
                    f"t = {pub['near_circular_time']}: {'holds' if ok else 'differs'} (e <= 0.1 and |dt| <= {tol:g})")
    i, j = int(np.argmax(e)), int(np.argmin(c))
    rows.append(f"extremes along the flight: max e = {e[i]:.6f} at t = {t[i]:.4f}, min c = {c[j]:.6f} at "
                f"t = {t[j]:.4f}, min e = {np.min(e):.6f} at t = {t[int(np.argmin(e))]:.4f}"
                + (" (a near-rectilinear passage)" if e[i] > 0.99 else ""))
    if "e_max_time" in pub:
        i = int(np.argmax(e))
        ok = e[i] > e[0] and e[i] > 0.9
        rows.append(f"maximum eccentricity {e[i]:.6f} (initial {e[0]:.6f}); paper: close to one and above the "
                    f"initial value: {'holds' if ok else 'differs'} (criterion e_max > e0 and e_max > 0.9)")
    if "extrema_count" in pub:
        want = str(pub["extrema_count"])
        nc, ne = len(_interior_extrema(t, c)), len(_interior_extrema(t, e))
        ok = (nc == 1 and ne == 1) if want == "one" else (nc > 1 or ne > 1)
        said = "exactly one each" if want == "one" else "several"
        rows.append(f"interior extrema: c has {nc}, e has {ne}; paper: {said}: {'holds' if ok else 'differs'}")
    if "p_at_time" in pub:
        ta = float(pub["p_at_time"])
        p = np.array([np.interp(ta, t, prof["p"][:, j]) for j in range(3)])
        want = float(pub.get("p1_p2_value", 0.0))
        ok = abs(p[0] - want) <= 0.003 and abs(p[1] - want) <= 0.003
        rows.append(f"p1 = {p[0]:.5f}, p2 = {p[1]:.5f} at t = {ta}; paper: p1 ≈ p2 ≈ {want}: "
                    f"{'holds' if ok else 'differs'} (within 0.003)")
    if "lambda_feature_time" in pub:
        tl = float(pub["lambda_feature_time"])
        # the paper's features of a Lambda component near tl: sign changes, local extrema
        features = (("lambda_sign_changes", _sign_changes, "changes sign", "never", "at"),
                    ("lambda_local_extrema", _interior_extrema, "has local extrema", "none", "a local extremum at"))
        for key, find, what, nothing, paper in features:
            for name in pub.get(key, []):
                j = ["L0", "L1", "L2", "L3"].index(name)
                found = find(t, prof["L"][:, j])
                near = min(found, key=lambda s: abs(s - tl)) if found else None
                ok = near is not None and abs(near - tl) <= tol
                rows.append(f"{name} {what} at t = {', '.join(f'{s:.4f}' for s in found) or nothing}; paper: "
                            f"{paper} t = {tl}: {'holds' if ok else 'differs'}"
                            + (f" (nearest |dt| = {abs(near - tl):.4f})" if found else ""))
    if pub.get("slow_quaternion", False):
        L = prof["L"]
        span = np.max(L, axis=0) - np.min(L, axis=0)
        rows.append("quaternion component ranges over the flight: " + ", ".join(f"L{j} {span[j]:.4f}" for j in range(4))
                    + f"; paper: slowly changing: {'holds' if np.max(span) < 0.1 else 'differs'} (all ranges < 0.1)")
    return rows


# --------------------------------------------------------------------------------------------
# Solutions


def to_solution(problem: Problem, bvp: Reorientation, ext: Extremal, opts, *, rank, count, wall, extra=None):
    form = ext.formulation
    p = ext.params
    bp = bvp.boundary_problem(jnp.asarray(p.target), p.end, p.w, form)
    res = ext.result
    if form == "paper":
        res = dataclasses.replace(res, z=np.asarray(bvp.embed(jnp.asarray(res.z))))
    lam8 = np.asarray(res.z)[:8]
    _, n0, kappa = reduce_costates(bvp.quat0, jnp.asarray(lam8))
    sign = target_sign(ext.xf, p.target)
    info = {
        "extremal_rank": rank, "extremals_found": count, "origin": ext.origin, "also_found_by": list(ext.also),
        "end_sign": "+Lambda*" if sign > 0 else "-Lambda*",
        "formulation": form,
        "objective_paper_gauge": float(ext.paper.aux["objective"]),
        "objective_full": float(ext.full.aux["objective"]) if ext.full is not None and ext.full.converged else None,
        "residual_paper_gauge": float(ext.paper.residual_norm),
        "reduced_costates0": np.asarray(ext.paper.z).tolist(),
        "reduced_costates_names": ["rho", "s1", "e", "N1", "N2", "N3"] + (["T"] if bvp.free_end else [])
        + (["lam0"] if bvp.normalise else []),
        "chi_minus_N3_over_2_at_0": float(kappa), "N0_at_0": float(n0),
        "invariants_drift_paper_gauge": np.asarray(ext.paper.aux.get("invariants", [np.nan, np.nan])).tolist(),
        "kind": bvp.kind,
        **(extra or {}),
    }
    sol = build_solution(problem, bp, res, control_tol=opts["control_tolerance"], n_max=opts["max_samples"],
                         wall_time=wall, message=res.message, extra=info)
    H = np.asarray(sol.trajectory["hamiltonian"])
    more = {"hamiltonian_end": float(H[-1]), "hamiltonian_spread": float(np.max(H) - np.min(H))}
    if bvp.kind == TIME:
        # the file's objective is final_time (the end of t), which the verifiers recompute
        U = np.asarray(sol.control["values"])
        more.update(minimum_time=float(sol.independent["end"]),
                    max_abs_pnorm_minus_1=float(np.max(np.abs(np.linalg.norm(U, axis=1) - 1.0))))
    if bvp.kind == WEIGHTED:
        more["price_on_time"] = float(p.w)
    return sol.with_extra(**more)


def _failure(problem, mode, t0):
    """No extremal: a Solution of the best attempt (or of zero thrust), marked not converged."""
    sol = fly_problem(problem)
    return sol.with_(status="not_converged", method="indirect", wall_time=time.perf_counter() - t0,
                     message=(f"no {mode} extremal found: try more multi-start points ([solver.indirect] multistart), "
                              "a larger start_scale, or --init with a solution of a nearby problem"))


__all__ = ["feature_rows", "to_solution"]
