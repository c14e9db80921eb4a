"""Pseudo-arclength continuation of ``r(z, tau) = 0`` in a scalar parameter, with fold detection.

Keller's method: the curve ``y = (z, tau)`` is followed by arclength. At a point, the tangent ``t``
is the unit null vector of ``[∂r/∂z, ∂r/∂tau]`` oriented like the previous one; the predictor is
``y + h t``; the corrector is Newton on ``(r(y), t · (y - y_pred)) = 0`` (a chord Newton with the
last point's Jacobian when a residual-only function is given). A step is refused (and
``h`` halved) when the corrector needs too many iterations or fails, or when the new tangent turns
by more than ``max_turn`` radians: this is what keeps the path on one family instead of jumping
to a neighbouring one. A *fold* is a sign change of the tangent's ``tau`` component: the family
turns back in the parameter. Every fold is logged; with ``stop_at_fold`` the continuation stops
there (status "fold"), otherwise it follows the family around it.

The last point is landed exactly on ``tau_end`` by a Newton solve at fixed ``tau``.
``rjp(z, tau) -> (r, Jz, Jtau, aux)`` (NumPy-compatible arrays); ``record(z, tau, aux)`` returns
what to keep of each accepted point; ``stop(z, tau, aux)`` ends the path at an accepted point by
returning a reason (status "stopped"): the costates grew past a bound, or the caller found what
it followed the path for.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg


@dataclass
class ContinuationResult:
    status: str  # "reached" | "fold" | "stalled" | "max_steps" | "stopped"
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

    @property
    def stopped(self) -> bool:
        """The caller's ``stop`` ended the path (its reason is the message)."""
        return self.status == "stopped"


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


def pseudo_arclength(rjp, z0, tau0, tau_end, *, res=None, step=0.05, min_step=1e-6, max_step=None, max_steps=400,
                     max_tau_step=None, tol=1e-10, corrector_iterations=10, max_turn=0.5, stop_at_fold=False,
                     record=None, stop=None, progress=None, label="continuation"):
    """Follow ``r(z, tau) = 0`` from ``(z0, tau0)`` (a solution) to ``tau = tau_end``.

    ``rjp(z, tau) -> (r, Jz, Jtau, aux)``; ``res(z, tau) -> (r, aux)`` (optional, cheaper): with it
    the corrector is a chord Newton (the augmented Jacobian of the last accepted point, factorised
    once per step), so each accepted step costs one Jacobian (for the new tangent) and a few
    residuals; without it the corrector uses ``rjp`` (full Newton).

    ``stop(z, tau, aux) -> str | None`` (optional): checked at every accepted point, the start and
    the landed end included, before ``record``; a string ends the continuation at that point
    (``z``, ``tau``, ``aux`` of the result) with status "stopped" and the string as the message,
    and the point is not recorded.

    ``max_step`` caps the step's arclength; ``max_tau_step`` (optional) caps its move in ``tau``
    too (the arclength over the tangent's ``tau`` component): where ``z`` moves much faster than
    ``tau`` (a 39-revolution GTO -> GEO's final time against the forces' share), a cap on the
    arclength alone holds ``tau``'s steps small even when the predictor lands on the path."""
    max_step = max_step or 8 * step
    direction = np.sign(tau_end - tau0) or 1.0
    z, tau = np.asarray(z0, float), float(tau0)
    r, Jz, Jt, aux = rjp(z, tau)
    Jz, Jt = np.asarray(Jz), np.asarray(Jt)
    res_out = ContinuationResult("max_steps", "", z, tau, aux)
    if not np.all(np.isfinite(np.asarray(r))) or np.max(np.abs(np.asarray(r))) > 1e3 * tol:
        res_out.status, res_out.message = "stalled", "the starting point is not a solution"
        return res_out
    if not (np.all(np.isfinite(Jz)) and np.all(np.isfinite(Jt))):
        res_out.status, res_out.message = "stalled", "the Jacobian at the starting point is not finite"
        return res_out
    t = _tangent(Jz, Jt, direction=direction)
    h = step
    say = progress or (lambda *a: None)

    def stopped_at(z, tau, aux):
        """The caller's reason to stop at this accepted point, if any (sets the result)."""
        reason = stop(z, tau, aux) if stop else None
        if reason is not None:
            res_out.status, res_out.message = "stopped", reason
        return reason is not None

    if stopped_at(z, tau, aux):
        return res_out
    if record:
        res_out.path.append(record(z, tau, aux))

    def correct(yp, t, Jz, Jt):
        """Corrector from the predictor ``yp``; returns (y, aux, ok, iterations)."""
        A = np.concatenate([np.concatenate([Jz, Jt[:, None]], axis=1), t[None, :]])
        try:
            lu = scipy.linalg.lu_factor(A)
        except (ValueError, np.linalg.LinAlgError):
            return yp, None, False, 0
        yc = yp.copy()
        for k in range(corrector_iterations):
            if res is not None:
                r, aux_ = res(yc[:-1], yc[-1])
            else:
                r, Jz_, Jt_, aux_ = rjp(yc[:-1], yc[-1])
                A = np.concatenate([np.concatenate([np.asarray(Jz_), np.asarray(Jt_)[:, None]], axis=1), t[None, :]])
                lu = scipy.linalg.lu_factor(A)
            r = np.asarray(r)
            if not np.all(np.isfinite(r)):
                return yc, None, False, k
            g = np.concatenate([r, [t @ (yc - yp)]])
            if np.max(np.abs(r)) <= tol and abs(g[-1]) <= 1e-8 * max(1.0, h):
                return yc, aux_, True, k
            dy = scipy.linalg.lu_solve(lu, g)
            if not np.all(np.isfinite(dy)):
                return yc, None, False, k
            yc = yc - dy
        return yc, None, False, corrector_iterations

    def land(zp):
        """Newton at tau = tau_end from zp (full Jacobians: the last point deserves them)."""
        zz = zp
        for _ in range(15):
            r, Jz_, Jt_, aux_ = rjp(zz, tau_end)
            r = np.asarray(r)
            if not np.all(np.isfinite(r)):
                return zz, aux_, False, np.inf
            rn = float(np.max(np.abs(r)))
            if rn <= tol:
                return zz, aux_, True, rn
            zz = zz + np.linalg.lstsq(np.asarray(Jz_), -r, rcond=None)[0]
        return zz, aux_, False, rn

    for it in range(max_steps):
        # land on tau_end when the next predictor would pass it
        if (tau + h * t[-1] - tau_end) * direction >= 0 and t[-1] * direction > 0:
            frac = (tau_end - tau) / (h * t[-1])
            zp = z + frac * h * t[:-1]
            zf, auxf, ok, rn = land(zp)
            if ok and np.max(np.abs(zf - zp)) < 10 * max(h, 1e-3) * (1 + np.max(np.abs(z))):
                res_out.z, res_out.tau, res_out.aux, res_out.steps = zf, float(tau_end), auxf, it
                if stopped_at(zf, tau_end, auxf):
                    return res_out
                res_out.status, res_out.message = "reached", f"{label}: reached tau = {tau_end:g} in {it} steps"
                if record:
                    res_out.path.append(record(zf, tau_end, auxf))
                say(f"  {label}: reached {tau_end:g} (|r| = {rn:.1e})")
                return res_out
            h *= 0.5
            res_out.rejected += 1
            if h < min_step:
                break
            continue
        y = np.concatenate([z, [tau]])
        yc, aux_, ok, k = correct(y + h * t, t, Jz, Jt)
        if ok:
            r_new, Jz_new, Jt_new, aux_ = rjp(yc[:-1], yc[-1])
            Jz_new, Jt_new = np.asarray(Jz_new), np.asarray(Jt_new)
            if not (np.all(np.isfinite(Jz_new)) and np.all(np.isfinite(Jt_new))):
                ok = False  # a flight that failed at the corrected point: a refused step, not a crash
            else:
                t_new = _tangent(Jz_new, Jt_new, prev=t)
                turn = float(np.arccos(np.clip(t_new @ t, -1.0, 1.0)))
                if turn > max_turn:
                    ok = False
        if not ok:
            h *= 0.5
            res_out.rejected += 1
            res_out.log.append({"step": it, "refused": True, "h": h})
            if h < min_step:
                res_out.status = "stalled"
                res_out.message = f"{label}: the step fell below {min_step:g} at tau = {tau:.8g} (a bifurcation " \
                                  "or a singular family): try another path"
                break
            continue
        fold = np.sign(t_new[-1]) != np.sign(t[-1]) and t[-1] != 0
        z, tau, aux, t, Jz, Jt = yc[:-1], float(yc[-1]), aux_, t_new, Jz_new, Jt_new
        res_out.z, res_out.tau, res_out.aux, res_out.steps = z, tau, aux, it + 1
        res_out.log.append({"step": it, "tau": tau, "h": h, "corrector_iterations": k, "turn": turn})
        say(f"  {label}: tau = {tau:.8g} (step {it + 1}, length {h:.3g}, {k} corrector iterations)")
        if stopped_at(z, tau, aux):
            return res_out
        if record:
            res_out.path.append(record(z, tau, aux))
        if fold:
            res_out.folds.append({"tau": tau, "step": it, "z": z.copy()})
            say(f"  {label}: FOLD at tau = {tau:.8g} (the family turns back)")
            if stop_at_fold:
                res_out.status = "fold"
                res_out.message = f"{label}: fold at tau = {tau:.8g}; the family does not continue to {tau_end:g}"
                return res_out
        if k <= 3:
            cap = max_step if max_tau_step is None else min(max_step, max_tau_step / max(abs(t[-1]), 1e-12))
            h = min(h * 1.5, cap)
        elif k >= 7:
            h *= 0.7
    else:
        res_out.message = f"{label}: step budget {max_steps} spent at tau = {tau:.8g}"
        return res_out
    if not res_out.message:
        res_out.message = f"{label}: stalled at tau = {tau:.8g}"
        res_out.status = "stalled"
    return res_out


__all__ = ["ContinuationResult", "pseudo_arclength"]
