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

import jax.numpy as jnp
import numpy as np

from ..solution import verify_solution
from .continuation import pseudo_arclength
from .quaternion import (
    ENERGY,
    WEIGHTED,
    Extremal,
    Params,
    Reorientation,
    end_hamiltonian,
    polish,
    profile,
    target_sign,
)
from .quaternion_report import _failure, feature_rows, to_solution


def follow_family(bvp: Reorientation, ext: Extremal, durations, progress=None, fd_step=1e-3):
    """Continuation of the fixed-duration extremal ``ext`` through ``durations`` (sorted, on one side
    of its duration): Newton from a secant predictor, and where that fails pseudo-arclength
    (`continuation.pseudo_arclength`, stopping at a fold) to the next duration. Returns
    ``(points, note)``: points are ``(T, Extremal, H(T), dJ/dT)`` with
    ``dJ/dT`` by central differences of step ``fd_step`` on the family (error O(fd_step^2));
    ``note`` says why the continuation stopped early ("" if it did not)."""
    out = []
    target = jnp.asarray(ext.params.target, float)
    T_prev, z_prev = ext.params.end, np.asarray(ext.paper.z, float)

    def rjp(z, T):
        return bvp.rjp_end(jnp.asarray(z), jnp.asarray(T, float), target, 0.0)

    T_pp, z_pp = None, None
    for T in durations:
        params = dataclasses.replace(ext.params, end=float(T))
        # a Newton step from the secant predictor first (cheap); pseudo-arclength (which sees folds)
        # when that fails
        guess = z_prev if T_pp is None else z_prev + (z_prev - z_pp) * (T - T_prev) / (T_prev - T_pp)
        r = bvp.newton(guess, params, max_iter=20)
        if not r.converged:
            size = 1.0 + float(np.max(np.abs(z_prev)))
            res = pseudo_arclength(rjp, z_prev, float(T_prev), float(T), step=0.05 * size, max_step=2.0 * size,
                                   max_steps=300, tol=1e-11, stop_at_fold=True,
                                   label=f"T {T_prev:.4f} -> {T:.4f}")
            if not res.reached:
                note = f"continuation stopped between T = {T_prev:.6f} and {T:.6f}: {res.message}"
                if progress:
                    progress("  " + note)
                return out, note
            r = bvp.newton(res.z, params, max_iter=10)
        if not r.converged:
            return out, f"Newton at T = {T:.6f}: {r.message}"
        e = Extremal(ENERGY, params, r, origin=ext.origin + f", continued to T = {T:.6g}")
        Js = [float(bvp.newton(r.z, dataclasses.replace(params, end=float(T) + d), max_iter=10).aux["objective"])
              for d in (-fd_step, fd_step)]
        out.append((float(T), e, end_hamiltonian(bvp, e), (Js[1] - Js[0]) / (2 * fd_step)))
        if progress:
            progress(f"  scan T = {T:.6f}: J = {e.J:.10g}, H(T) = {out[-1][2]:.6g}, dJ/dT = {out[-1][3]:.6g}, "
                     f"|r| = {r.residual_norm:.1e}")
        T_pp, z_pp, T_prev, z_prev = T_prev, z_prev, float(T), np.asarray(r.z, float)
    return out, ""


def scan_free_duration(problem, opts, energy: Reorientation, exts, progress=print, t_start=None):
    t_start = time.perf_counter() if t_start is None else t_start
    T0 = exts[0].params.end if exts else float(problem.final.guess or 1.0)
    lo = problem.final.lower if np.isfinite(problem.final.lower) else 0.5 * T0
    hi = problem.final.upper if np.isfinite(problem.final.upper) else 2.0 * T0
    grid = np.linspace(lo, hi, max(3, opts["scan_points"]))
    families, notes = [], []
    for i, ext in enumerate(exts):
        progress(f"indirect: scan of J(T), H(T) on [{lo:g}, {hi:g}] along extremal {i + 1} "
                 f"({'+' if target_sign(ext.xf, ext.params.target) > 0 else '-'}Lambda*, J(T0) = {ext.J:.10g})")
        h0 = end_hamiltonian(energy, ext)
        Js = [float(energy.newton(ext.paper.z, dataclasses.replace(ext.params, end=T0 + d), max_iter=10)
                    .aux["objective"]) for d in (-1e-3, 1e-3)]
        up, note_up = follow_family(energy, ext, [T for T in grid if T > T0], progress)
        down, note_down = follow_family(energy, ext, [T for T in grid[::-1] if T < T0], progress)
        pts = sorted(down + [(T0, ext, h0, (Js[1] - Js[0]) / 2e-3)] + up, key=lambda p: p[0])
        families.append(pts)
        notes.append("; ".join(n for n in (note_down, note_up) if n))
    if not families:
        return _failure(problem, "free-duration", t_start)
    scan = []
    stationary = []
    for i, pts in enumerate(families):
        T = np.array([p[0] for p in pts])
        J = np.array([p[1].J for p in pts])
        H = np.array([p[2] for p in pts])
        dJ = np.array([p[3] for p in pts])  # central differences of step 1e-3 on the family
        err = np.abs(dJ + H) / np.maximum(np.abs(H), 1e-300)
        changes = np.where(np.sign(H[:-1]) * np.sign(H[1:]) < 0)[0]
        scan.append({"family": i + 1, "end_sign": "+Lambda*" if target_sign(pts[0][1].xf, pts[0][1].params.target) > 0
                     else "-Lambda*", "T": T.tolist(), "J": J.tolist(), "H": H.tolist(),
                     "dJdT_differences": dJ.tolist(), "max_rel_err_dJdT_plus_H": float(np.nanmax(err)),
                     "H_sign_changes_between": [[float(T[j]), float(T[j + 1])] for j in changes],
                     "stopped_early": notes[i]})
        for j in changes:
            stationary.append((i, j, pts))
    rows = [f"the paper's free-duration formulation (min J, H(t*) = 0): scan of {len(grid)} durations on "
            f"[{lo:g}, {hi:g}]" + (f"; paper's t* = {problem.published['t_star']}" if "t_star" in problem.published
                                   else "")]
    for s in scan:
        rows.append(f"family {s['family']} ({s['end_sign']}): T {s['T'][0]:.4f}..{s['T'][-1]:.4f}, J from "
                    f"{s['J'][0]:.8g} to {s['J'][-1]:.8g}, H(T) in [{min(s['H']):.6g}, {max(s['H']):.6g}], "
                    f"dJ/dT = -H to {s['max_rel_err_dJdT_plus_H']:.1e} (central differences, step 1e-3), H changes "
                    f"sign: {'at ' + str(s['H_sign_changes_between']) if s['H_sign_changes_between'] else 'never'}"
                    + (f"; {s['stopped_early']}" if s["stopped_early"] else ""))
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
        sol = sol.with_(message=rows[-1])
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
        sol = sol.with_(status="no_stationary_duration", message=finding)
        rows += feature_rows(problem, profile(energy, ext))
    sol = sol.with_extra(duration_scan=scan, report_rows=rows).with_(wall_time=time.perf_counter() - t_start)
    sol = sol.with_(verification=verify_solution(sol))
    for r in rows:
        progress("  " + r)
    return sol


__all__ = ["follow_family", "scan_free_duration"]
