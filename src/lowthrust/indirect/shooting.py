"""Shooting: solve ``r(z) = 0`` for the unknowns of a `BoundaryProblem` (initial costates, free end,
multipliers).

Solvers (all return a `ShootingResult`; numerical failure is a status, never an exception, and a
non-finite residual is never reported as a small one):

* `newton_gd` — the "modified Newton method" of paper 000 combined with gradient descent on the
  squared residual: the Newton step ``J dz = -r`` (least squares, so a singular Jacobian still gives
  a step) damped by backtracking on ``phi = |r|^2 / 2`` (Armijo); when the backtracking fails to
  decrease ``phi`` (Newton stalls: a singular or misleading Jacobian, a fold), a steepest-descent
  step ``-J^T r`` on ``phi`` with its own backtracking; when both fail the status is "stalled".
* `scipy_solve` — `scipy.optimize.root` (``hybr``, ``lm``) or `least_squares` on the same residual
  and Jacobian (a second, independent solver for tests).
* `multi_start` — a vectorised (``vmap``) damped Newton from many starting points at once,
  ``lax.while_loop`` inside, then the best ``polish`` candidates refined by `newton_gd` and
  deduplicated.

The residual/Jacobian function is ``rj(z) -> (r, J, aux)`` (e.g.
`BoundaryProblem.residual_and_jacobian`); ``aux`` is passed through to the result.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np


@dataclass
class ShootingResult:
    z: np.ndarray
    residual: np.ndarray
    residual_norm: float  # max-norm of the residual (inf when the flight failed)
    status: str  # "converged" | "max_iterations" | "stalled" | "integration_failed"
    message: str
    iterations: int
    evaluations: int
    history: list = field(default_factory=list)
    aux: dict = field(default_factory=dict)
    solver: str = ""

    @property
    def converged(self) -> bool:
        return self.status == "converged"


def _norm(r):
    r = np.asarray(r, float)
    return float(np.max(np.abs(r))) if r.size and np.all(np.isfinite(r)) else (0.0 if not r.size else np.inf)


def _finite_or_none(v):
    try:
        f = float(np.asarray(v))
    except (TypeError, ValueError):
        return None
    return f if np.isfinite(f) else None


def _merit(r):
    r = np.asarray(r, float)
    return 0.5 * float(r @ r) if np.all(np.isfinite(r)) else np.inf


def newton_gd(rj, z0, *, residual=None, tol=1e-12, max_iter=60, min_damping=1e-6, gd_max_steps=30,
              progress=None, max_step=None, patience=None, floor=None):
    """Damped Newton + gradient descent on ``|r|^2/2`` (see the module docstring).

    ``rj(z) -> (r, J, aux)``; ``residual(z) -> (r, aux)`` (optional, cheaper: used for the trial
    points of the line searches). ``tol`` is on the max-norm of the residual. ``max_step``
    (optional) caps the max-norm of a Newton step (a trust region in its simplest form).
    ``patience`` (optional): stop as ``stalled`` when the smallest ``|r|`` has not halved in that many
    iterations (a residual at its noise floor, where more iterations only move in the noise).
    ``floor`` (optional): a stop that is not ``tol``'s (stalled, out of iterations) with ``|r|`` at
    most this is ``converged`` all the same, its message saying so: the residual at the flight's
    rounding floor (a 620-revolution minimum-time LEO raise stalls at 3.8e-12 against ``tol``
    1e-12; the answer is verified by its re-flight either way).
    """

    def stop(z, r, rn, status, message, *rest):
        if status in ("stalled", "max_iterations") and floor is not None and rn <= floor:
            status, message = "converged", f"{message}; |r| = {rn:.2e} <= {floor:g}: at the flight's rounding floor"
        return ShootingResult(z, r, rn, status, message, *rest)

    if residual is None:
        def residual(z):
            r, _, aux = rj(z)
            return r, aux
    z = np.asarray(z0, float).copy()
    r, J, aux = rj(z)
    r, J = np.asarray(r), np.asarray(J)
    evals = 1
    history = []
    if not np.all(np.isfinite(r)):
        return stop(z, r, np.inf, "integration_failed",
                    "the starting point's flight failed (non-finite or the integrator gave up): "
                    "try smaller costates or another start", 0, evals, history, aux, "newton_gd")
    phi = _merit(r)
    for it in range(1, max_iter + 1):
        rn = _norm(r)
        history.append({"iteration": it - 1, "residual": rn, "worst_constraint": rn,
                        "objective": _finite_or_none(aux.get("objective") if isinstance(aux, dict) else None)})
        if progress:
            progress(f"  shooting it {it - 1:3d}  |r| = {rn:.3e}")
        if rn <= tol:
            return stop(z, r, rn, "converged", f"|r| = {rn:.2e} <= {tol:g}", it - 1, evals, history,
                        aux, "newton_gd")
        if patience and it > patience and min(h["residual"] for h in history[-patience:]) > 0.5 * min(
                h["residual"] for h in history[:-patience]):
            return stop(z, r, rn, "stalled", f"|r| = {rn:.2e}: not halved in {patience} iterations "
                        f"(tolerance {tol:g})", it - 1, evals, history, aux, "newton_gd")
        if not np.all(np.isfinite(J)):
            return stop(z, r, rn, "stalled", "the Jacobian is not finite", it - 1, evals, history, aux,
                        "newton_gd")
        dz = np.linalg.lstsq(J, -r, rcond=None)[0]
        if max_step is not None:
            big = np.max(np.abs(dz))
            if big > max_step:
                dz *= max_step / big
        accepted = False
        t = 1.0
        slope = -2.0 * phi  # directional derivative of phi along an exact Newton step
        while t >= min_damping:
            zt = z + t * dz
            rt, auxt = residual(zt)
            evals += 1
            rt = np.asarray(rt)
            phit = _merit(rt)
            if phit <= phi + 1e-4 * t * slope:
                accepted = True
                break
            t *= 0.5
        if not accepted:  # Newton stalls: gradient descent on phi
            g = J.T @ r
            gg = float(g @ g)
            if gg == 0 or not np.isfinite(gg):
                return stop(z, r, rn, "stalled", "Newton and gradient descent both stalled "
                            "(zero gradient of |r|^2): try another start", it - 1, evals, history, aux,
                            "newton_gd")
            t = phi / gg  # the step that would zero phi if it were linear
            for _ in range(gd_max_steps):
                zt = z - t * g
                rt, auxt = residual(zt)
                evals += 1
                rt = np.asarray(rt)
                phit = _merit(rt)
                if phit <= phi - 1e-4 * t * gg:
                    accepted = True
                    break
                t *= 0.5
            if not accepted:
                return stop(z, r, rn, "stalled", "Newton and gradient descent both failed to decrease "
                            "|r|^2 (a local minimum of the residual, not a root): try another start or "
                            "continuation", it - 1, evals, history, aux, "newton_gd")
            history[-1]["gradient_step"] = True
        history[-1]["damping"] = float(t)
        z = zt
        if _norm(rt) <= tol:  # converged: the next turn returns, and needs no Jacobian here
            r, aux = rt, auxt
        else:
            r, J, aux = rj(z)
            r, J = np.asarray(r), np.asarray(J)
            evals += 1
        phi = _merit(r)
    rn = _norm(r)
    status = "converged" if rn <= tol else "max_iterations"
    return stop(z, r, rn, status, f"|r| = {rn:.2e} after {max_iter} iterations (tol {tol:g})",
                max_iter, evals, history, aux, "newton_gd")


def broyden(residual, z0, J0, *, tol=1e-12, max_iter=10, max_halvings=4):
    """Broyden's (good) method from the Jacobian ``J0`` of a nearby point: each iteration one
    residual, no Jacobian. ``residual(z) -> (r, aux)``. A step is halved (at most ``max_halvings``
    times) until ``|r|^2`` falls; when it cannot, or after ``max_iter`` iterations, the result is
    not converged (``stalled`` / ``max_iterations``) at the best point, for Newton to finish.

    Why: on a continuation path the predictor's Jacobian is that of the previous point, close
    enough for a secant method; a Newton corrector recomputes it every iteration (on the 2-rev
    Earth -> Venus fuel flow a Jacobian costs about 20 residuals)."""
    z = np.asarray(z0, float).copy()
    r, aux = residual(z)
    r = np.asarray(r)
    B = np.array(J0, float)
    evals, history = 1, []
    if not np.all(np.isfinite(r)):
        return ShootingResult(z, r, np.inf, "integration_failed", "the starting point's flight failed", 0, evals,
                              history, aux, "broyden")
    for it in range(max_iter + 1):
        rn = _norm(r)
        history.append({"iteration": it, "residual": rn})
        if rn <= tol:
            return ShootingResult(z, r, rn, "converged", f"|r| = {rn:.2e} <= {tol:g}", it, evals, history, aux,
                                  "broyden")
        if it == max_iter:
            break
        dz = np.linalg.lstsq(B, -r, rcond=None)[0]
        phi, t = _merit(r), 1.0
        for _ in range(max_halvings + 1):
            rt, auxt = residual(z + t * dz)
            evals += 1
            rt = np.asarray(rt)
            if _merit(rt) < phi:
                break
            t *= 0.5
        else:
            return ShootingResult(z, r, rn, "stalled", f"|r| = {rn:.2e}: the secant step does not lower |r|",
                                  it, evals, history, aux, "broyden")
        step = t * dz
        B += np.outer(rt - r - B @ step, step) / float(step @ step)
        z, r, aux = z + step, rt, auxt
    rn = _norm(r)
    return ShootingResult(z, r, rn, "max_iterations", f"|r| = {rn:.2e} after {max_iter} iterations (tol {tol:g})",
                          max_iter, evals, history, aux, "broyden")


def scipy_solve(rj, z0, *, tol=1e-12, method="hybr", max_evals=2000):
    """`scipy.optimize.root` (``hybr``, ``lm``) or ``least_squares`` (``method="least_squares"``)
    on the same residual and AD Jacobian."""
    from scipy.optimize import least_squares, root

    cache = {}

    def ev(z):
        key = np.asarray(z, float).tobytes()
        if key not in cache:
            r, J, aux = rj(np.asarray(z, float))
            cache.clear()
            cache[key] = (np.asarray(r), np.asarray(J), aux)
        return cache[key]

    def fun(z):
        r = ev(z)[0]
        return np.where(np.isfinite(r), r, 1e10)

    def jac(z):
        return np.nan_to_num(ev(z)[1])

    if method == "least_squares":
        out = least_squares(fun, np.asarray(z0, float), jac=jac, xtol=1e-15, ftol=1e-15, gtol=1e-15,
                            max_nfev=max_evals)
        z, nfev = out.x, out.nfev
    else:
        opts = {"xtol": 1e-14} if method == "hybr" else {"xtol": 1e-15, "ftol": 1e-15}
        out = root(fun, np.asarray(z0, float), jac=jac, method=method, options=opts)
        z, nfev = out.x, getattr(out, "nfev", 0)
    r, _, aux = rj(z)
    rn = _norm(r)
    status = "converged" if rn <= tol else ("integration_failed" if not np.isfinite(rn) else "stalled")
    return ShootingResult(np.asarray(z), np.asarray(r), rn, status, f"scipy {method}: {out.message}; |r| = {rn:.2e}",
                          int(nfev), int(nfev), [], aux, f"scipy_{method}")


def batched_newton(residual, Z0, *, iterations=40, tol=1e-11, max_step=None):
    """Damped Newton from every row of ``Z0`` at once (``vmap`` over a ``lax.while_loop``).

    ``residual(z) -> r`` is pure JAX (non-finite when the flight fails). Each start halves its
    damping until ``|r|^2`` decreases (at most 10 halvings) and stops at ``tol`` or after
    ``iterations``. Returns ``(Z, residual max-norms)``, NumPy arrays (``inf`` where it failed).
    """
    jac = jax.jacfwd(residual)

    def merit(r):
        return jnp.where(jnp.all(jnp.isfinite(r)), 0.5 * jnp.dot(r, r), jnp.inf)

    def one(z0):
        r0 = residual(z0)

        def cond(c):
            z, r, it = c
            return (it < iterations) & (jnp.max(jnp.abs(r)) > tol) & jnp.all(jnp.isfinite(r))

        def body(c):
            z, r, it = c
            J = jac(z)
            dz = jnp.linalg.lstsq(J, -r)[0]
            dz = jnp.where(jnp.all(jnp.isfinite(dz)), dz, 0.0)
            if max_step is not None:
                big = jnp.max(jnp.abs(dz))
                dz = jnp.where(big > max_step, dz * (max_step / big), dz)
            phi = merit(r)

            def ls_cond(c2):
                t, rt, k = c2
                return (merit(rt) > phi * (1 - 1e-4 * t)) & (k < 10)

            def ls_body(c2):
                t, rt, k = c2
                t = 0.5 * t
                return t, residual(z + t * dz), k + 1

            t, rt, k = jax.lax.while_loop(ls_cond, ls_body, (1.0, residual(z + dz), 0))
            ok = merit(rt) < phi
            return jnp.where(ok, z + t * dz, z), jnp.where(ok, rt, r), jnp.where(ok, it + 1, iterations)

        z, r, _ = jax.lax.while_loop(cond, body, (z0, r0, 0))
        rn = jnp.where(jnp.all(jnp.isfinite(r)), jnp.max(jnp.abs(r)), jnp.inf)
        return z, rn

    Z, rn = jax.jit(jax.vmap(one))(jnp.asarray(Z0, float))
    return np.asarray(Z), np.asarray(rn)


def multi_start(residual, rj, Z0, *, tol=1e-12, screen_tol=1e-6, iterations=40, polish=4, max_step=None,
                distinct=1e-6, progress=None):
    """Vectorised Newton from every row of ``Z0``, then `newton_gd` from the ``polish`` best.

    Returns the list of distinct converged `ShootingResult` (distinct: max-norm difference of the
    unknowns above ``distinct`` relative), best residual first, and the batch residual norms.
    """
    Z, rn = batched_newton(residual, Z0, iterations=iterations, tol=tol, max_step=max_step)
    order = np.argsort(rn)
    found: list[ShootingResult] = []
    for i in order[:polish]:
        if not np.isfinite(rn[i]) or rn[i] > screen_tol:
            continue
        res = newton_gd(rj, Z[i], tol=tol, max_iter=20)
        if not res.converged:
            continue
        if any(np.max(np.abs(res.z - f.z)) <= distinct * max(1.0, np.max(np.abs(f.z))) for f in found):
            continue
        found.append(res)
        if progress:
            progress(f"  multi-start: start {i} converged, |r| = {res.residual_norm:.2e}")
    return found, rn


__all__ = ["ShootingResult", "batched_newton", "multi_start", "newton_gd", "scipy_solve"]
