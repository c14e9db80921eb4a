"""Pseudo-arclength continuation of ``r(z, tau) = 0`` in a scalar parameter, with fold detection.

Keller's method: the curve ``y = (z, tau)`` is followed by arclength. At a point, the tangent ``t``
is the unit null vector of ``[∂r/∂z, ∂r/∂tau]`` oriented like the previous one; the predictor is
``y + h t``; the corrector is Newton on ``(r(y), t · (y - y_pred)) = 0``. A step is refused (and
``h`` halved) when the corrector needs too many iterations or fails, or when the new tangent turns
by more than ``max_turn`` radians: this is what keeps the path on one family instead of jumping
to a neighbouring one. A *fold* is a sign change of the tangent's ``tau`` component: the family
turns back in the parameter. Every fold is logged; with ``stop_at_fold`` the continuation stops
there (status "fold"), otherwise it follows the family around it.

The last point is landed exactly on ``tau_end`` by a Newton solve at fixed ``tau``.
``rjp(z, tau) -> (r, Jz, Jtau, aux)`` (NumPy-compatible arrays); ``record(z, tau, aux)`` returns
what to keep of each accepted point.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class ContinuationResult:
    status: str  # "reached" | "fold" | "stalled" | "max_steps"
    message: str
    z: np.ndarray
    tau: float
    aux: dict
    path: list = field(default_factory=list)  # recorded points
    folds: list = field(default_factory=list)  # {"tau", "step", "z"} where the tangent's tau turned
    steps: int = 0
    rejected: int = 0
    log: list = field(default_factory=list)

    @property
    def reached(self) -> bool:
        return self.status == "reached"


def _tangent(Jz, Jt, prev=None, direction=1.0):
    A = np.concatenate([Jz, Jt[:, None]], axis=1)
    _, _, vt = np.linalg.svd(A)
    t = vt[-1]
    if prev is not None:
        if t @ prev < 0:
            t = -t
    elif np.sign(t[-1]) != np.sign(direction) and t[-1] != 0:
        t = -t
    return t


def _newton_fixed_tau(rjp, z, tau, tol, max_iter=15):
    for _ in range(max_iter):
        r, Jz, Jt, aux = rjp(z, tau)
        r = np.asarray(r)
        if not np.all(np.isfinite(r)):
            return z, aux, False, np.inf
        if np.max(np.abs(r)) <= tol:
            return z, aux, True, float(np.max(np.abs(r)))
        z = z + np.linalg.lstsq(np.asarray(Jz), -r, rcond=None)[0]
    r, Jz, Jt, aux = rjp(z, tau)
    rn = float(np.max(np.abs(r))) if np.all(np.isfinite(r)) else np.inf
    return z, aux, rn <= tol, rn


def pseudo_arclength(rjp, z0, tau0, tau_end, *, step=0.05, min_step=1e-6, max_step=None, max_steps=400,
                     tol=1e-10, corrector_iterations=8, max_turn=0.5, stop_at_fold=False, record=None,
                     progress=None, label="continuation"):
    """Follow ``r(z, tau) = 0`` from ``(z0, tau0)`` (a solution) to ``tau = tau_end``."""
    max_step = max_step or 8 * step
    direction = np.sign(tau_end - tau0) or 1.0
    z, tau = np.asarray(z0, float), float(tau0)
    r, Jz, Jt, aux = rjp(z, tau)
    Jz, Jt = np.asarray(Jz), np.asarray(Jt)
    res = ContinuationResult("max_steps", "", z, tau, aux)
    if not np.all(np.isfinite(np.asarray(r))) or np.max(np.abs(np.asarray(r))) > 1e3 * tol:
        res.status, res.message = "stalled", "the starting point is not a solution"
        return res
    t = _tangent(Jz, Jt, direction=direction)
    h = step
    say = progress or (lambda *a: None)
    if record:
        res.path.append(record(z, tau, aux))
    for it in range(max_steps):
        # land on tau_end when the next predictor would pass it
        if (tau + h * t[-1] - tau_end) * direction >= 0 and t[-1] * direction > 0:
            frac = (tau_end - tau) / (h * t[-1])
            zp = z + frac * h * t[:-1]
            zf, auxf, ok, rn = _newton_fixed_tau(rjp, zp, tau_end, tol)
            if ok and np.max(np.abs(zf - zp)) < 10 * max(h, 1e-3) * (1 + np.max(np.abs(z))):
                res.z, res.tau, res.aux, res.steps = zf, float(tau_end), auxf, it
                res.status, res.message = "reached", f"{label}: reached tau = {tau_end:g} in {it} steps"
                if record:
                    res.path.append(record(zf, tau_end, auxf))
                say(f"  {label}: reached {tau_end:g} (|r| = {rn:.1e})")
                return res
            h *= 0.5
            res.rejected += 1
            if h < min_step:
                break
            continue
        y = np.concatenate([z, [tau]])
        yp = y + h * t
        yc = yp.copy()
        ok = False
        k = 0
        for k in range(corrector_iterations):  # noqa: B007 (k is the iteration count used below)
            r, Jz_, Jt_, aux_ = rjp(yc[:-1], yc[-1])
            r = np.asarray(r)
            if not np.all(np.isfinite(r)):
                break
            g = np.concatenate([r, [t @ (yc - yp)]])
            if np.max(np.abs(r)) <= tol and abs(g[-1]) <= 1e-8 * max(1.0, h):
                ok = True
                break
            A = np.concatenate([np.concatenate([np.asarray(Jz_), np.asarray(Jt_)[:, None]], axis=1), t[None, :]])
            yc = yc - np.linalg.lstsq(A, g, rcond=None)[0]
        if ok:
            t_new = _tangent(np.asarray(Jz_), np.asarray(Jt_), prev=t)
            turn = float(np.arccos(np.clip(t_new @ t, -1.0, 1.0)))
            if turn > max_turn:
                ok = False
        if not ok:
            h *= 0.5
            res.rejected += 1
            res.log.append({"step": it, "refused": True, "h": h})
            if h < min_step:
                res.status = "stalled"
                res.message = f"{label}: the step fell below {min_step:g} at tau = {tau:.8g} (a bifurcation or " \
                              "a singular family): try another path"
                break
            continue
        fold = np.sign(t_new[-1]) != np.sign(t[-1]) and t[-1] != 0
        z, tau, aux, t = yc[:-1], float(yc[-1]), aux_, t_new
        res.z, res.tau, res.aux, res.steps = z, tau, aux, it + 1
        entry = {"step": it, "tau": tau, "h": h, "corrector_iterations": k, "turn": turn}
        res.log.append(entry)
        if record:
            res.path.append(record(z, tau, aux))
        if fold:
            res.folds.append({"tau": tau, "step": it, "z": z.copy()})
            say(f"  {label}: FOLD at tau = {tau:.8g} (the family turns back)")
            if stop_at_fold:
                res.status = "fold"
                res.message = f"{label}: fold at tau = {tau:.8g}; the family does not continue to {tau_end:g}"
                return res
        if k <= 3:
            h = min(h * 1.5, max_step)
        elif k >= 6:
            h *= 0.7
    else:
        res.message = f"{label}: step budget {max_steps} spent at tau = {tau:.8g}"
        return res
    if not res.message:
        res.message = f"{label}: stalled at tau = {tau:.8g}"
        res.status = "stalled"
    return res


__all__ = ["ContinuationResult", "pseudo_arclength"]
