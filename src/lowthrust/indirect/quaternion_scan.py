"""The paper's free-duration formulation, reported honestly: J(T) and H(T) along each family.

Paper 000 asks for ``min J`` over a free duration with ``H(t*) = 0``. With the correct
transversality conditions ``H(T) = |p(T)|^2`` (unsaturated) or ``|n(T)| - 1`` (saturated) on
every fixed-duration extremal, and ``dJ/dT = -H(T)`` (REFERENCE.md): a stationary duration needs
``H = 0``. This module follows every energy extremal found at the file's guess through the
durations ``[final] lower .. upper`` (``scan_points`` of them, by continuation in T with a secant
predictor), records J, H(T) and the shooting residual at each, checks ``dJ/dT = -H`` by central
differences, and looks for a sign change of H. If there is one, the stationary duration is solved
for (the free-end problem ``H(T) = 0``) and returned as converged; if not, the extremal at the
guess is returned with status ``"no_stationary_duration"`` and the finding as its message (the CLI
exits 1). It never reports a t* that is not a root of H.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from .quaternion import ENERGY, WEIGHTED, Extremal, Params, Reorientation, polish, target_sign


def follow_family(bvp: Reorientation, ext: Extremal, durations, progress=None):
    """Continuation of the fixed-duration extremal ``ext`` through ``durations`` (sorted, one side of
    ``ext``'s duration). Returns a list of (T, Extremal) for the durations reached."""
    from .quaternion_solve import end_hamiltonian

    out = []
    T_prev, z_prev = ext.params.end, np.asarray(ext.paper.z, float)
    T_pp, z_pp = None, None
    for T in durations:
        sub = [T]
        while sub:
            Tt = sub[0]
            guess = z_prev if T_pp is None else z_prev + (z_prev - z_pp) * (Tt - T_prev) / (T_prev - T_pp)
            params = dataclasses.replace(ext.params, end=float(Tt))
            r = bvp.newton(guess, params, max_iter=30)
            if r.converged:
                T_pp, z_pp, T_prev, z_prev = T_prev, z_prev, Tt, np.asarray(r.z, float)
                sub.pop(0)
                if Tt == T:
                    e = Extremal(ENERGY, params, r, origin=ext.origin + f", continued to T = {T:.6g}")
                    out.append((float(T), e, end_hamiltonian(bvp, e)))
                    if progress:
                        progress(f"  scan T = {T:.6f}: J = {e.J:.10g}, H(T) = {out[-1][2]:.6g}, "
                                 f"|r| = {r.residual_norm:.1e}")
            else:
                mid = 0.5 * (T_prev + Tt)
                if abs(Tt - T_prev) < 1e-4 * max(1.0, abs(T)):
                    if progress:
                        progress(f"  scan stopped at T = {T_prev:.6f}: {r.message}")
                    return out
                sub.insert(0, mid)
    return out


def scan_free_duration(problem, opts, energy: Reorientation, exts, progress=print, t_start=None):
    from ..solution import verify_solution
    from .quaternion_solve import end_hamiltonian, feature_rows, profile, to_solution

    t_start = time.perf_counter() if t_start is None else t_start
    T0 = exts[0].params.end if exts else float(problem.final.guess or 1.0)
    lo = problem.final.lower if np.isfinite(problem.final.lower) else 0.5 * T0
    hi = problem.final.upper if np.isfinite(problem.final.upper) else 2.0 * T0
    grid = np.linspace(lo, hi, max(3, opts["scan_points"]))
    families = []
    for i, ext in enumerate(exts):
        progress(f"indirect: scan of J(T), H(T) on [{lo:g}, {hi:g}] along extremal {i + 1} "
                 f"({'+' if target_sign(ext.xf, ext.params.target) > 0 else '-'}Lambda*, J(T0) = {ext.J:.10g})")
        h0 = end_hamiltonian(energy, ext)
        up = follow_family(energy, ext, [T for T in grid if T > T0], progress)
        down = follow_family(energy, ext, [T for T in grid[::-1] if T < T0], progress)
        pts = sorted(down + [(T0, ext, h0)] + up, key=lambda p: p[0])
        families.append(pts)
    if not families:
        from .quaternion_solve import _failure

        return _failure(problem, "free-duration", t_start)
    scan = []
    stationary = []
    for i, pts in enumerate(families):
        T = np.array([p[0] for p in pts])
        J = np.array([p[1].J for p in pts])
        H = np.array([p[2] for p in pts])
        dJ = np.gradient(J, T) if len(T) >= 3 else np.full_like(T, np.nan)
        # interior central differences are O(dT^2); compare there only
        err = np.abs(dJ[1:-1] + H[1:-1]) / np.maximum(np.abs(H[1:-1]), 1e-300) if len(T) >= 3 else np.array([np.nan])
        changes = np.where(np.sign(H[:-1]) * np.sign(H[1:]) < 0)[0]
        scan.append({"family": i + 1, "end_sign": "+Lambda*" if target_sign(pts[0][1].xf, pts[0][1].params.target) > 0
                     else "-Lambda*", "T": T.tolist(), "J": J.tolist(), "H": H.tolist(),
                     "dJdT_differences": dJ.tolist(), "max_rel_err_dJdT_plus_H": float(np.nanmax(err)),
                     "H_sign_changes_between": [[float(T[j]), float(T[j + 1])] for j in changes]})
        for j in changes:
            stationary.append((i, j, pts))
    rows = [f"the paper's free-duration formulation (min J, H(t*) = 0): scan of {len(grid)} durations on "
            f"[{lo:g}, {hi:g}]" + (f"; paper's t* = {problem.published['t_star']}" if "t_star" in problem.published
                                   else "")]
    for s in scan:
        rows.append(f"family {s['family']} ({s['end_sign']}): T {s['T'][0]:.4f}..{s['T'][-1]:.4f}, J from "
                    f"{s['J'][0]:.8g} to {s['J'][-1]:.8g}, H(T) in [{min(s['H']):.6g}, {max(s['H']):.6g}], "
                    f"dJ/dT = -H to {s['max_rel_err_dJdT_plus_H']:.1e} (central differences), H changes sign: "
                    f"{'at ' + str(s['H_sign_changes_between']) if s['H_sign_changes_between'] else 'never'}")
    found = []
    for i, j, pts in stationary:  # a genuine root of H: solve the free-end problem H(T) = 0 from the bracket
        a, b = pts[j], pts[j + 1]
        start = a if abs(a[2]) < abs(b[2]) else b
        wbvp = Reorientation(problem, opts, WEIGHTED)
        z0 = np.concatenate([np.asarray(start[1].paper.z), [start[0]]])
        r = wbvp.newton(z0, Params(start[1].params.target, start[0], 0.0))
        if r.converged:
            wext = polish(wbvp, Extremal(WEIGHTED, Params(start[1].params.target, float(r.z[6]), 0.0), r,
                                         origin=f"stationary duration of family {i + 1}"), progress)
            found.append((wbvp, wext))
    if found:
        found.sort(key=lambda f: f[1].J)
        wbvp, wext = found[0]
        sol = to_solution(problem, wbvp, wext, opts, rank=1, count=len(found), wall=time.perf_counter() - t_start)
        rows.append(f"stationary duration found: T = {wext.end:.10g}, J = {wext.J:.10g}, H(T) = "
                    f"{sol.extra['hamiltonian_end']:.2e}")
        sol.message = rows[-1]
    else:
        best = min((p for pts in families for p in pts if abs(p[0] - T0) < 1e-12), key=lambda p: p[1].J)
        ext = polish(energy, best[1], progress)
        sol = to_solution(problem, energy, ext, opts, rank=1, count=len(families), wall=time.perf_counter() - t_start)
        hmin = min(min(s["H"]) for s in scan)
        finding = (f"no stationary duration in [{lo:g}, {hi:g}]: H(T) > 0 along every family found "
                   f"(min H = {hmin:.6g}), so J decreases as T grows (dJ/dT = -H) and the free-duration "
                   "problem as posed has no solution there; the solution written is the extremal at the "
                   f"guess T = {T0:g}")
        rows.append(finding)
        sol.status = "no_stationary_duration"
        sol.message = finding
        rows += feature_rows(problem, profile(energy, ext))
    sol.extra["duration_scan"] = scan
    sol.extra["report_rows"] = rows
    sol.wall_time = time.perf_counter() - t_start
    sol.verification = verify_solution(sol)
    for r in rows:
        progress("  " + r)
    return sol


__all__ = ["follow_family", "scan_free_duration"]
