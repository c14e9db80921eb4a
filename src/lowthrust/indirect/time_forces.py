r"""Minimum time under the forces of ``[forces]`` (the shadow, third bodies, radiation pressure):
the maximum principle on the model ``mee`` itself, forces and all, with a continuation in the
forces from the two-body extremal.

Problem. ``min t_f``, the model ``mee`` (state ``x = (p, ex, ey, ix, iy, l, m)``, thrust fraction
``u``, ``|u| <= 1``) under its forces, the end free, targets on the orbit's elements (or derived
ones: ``a``, ``e``, ``i``), the mass free. Maximum form, ``phi = t_f``, ``L = 0``; the unknowns
``(lam(t0), t_f, lam0)`` with ``|lam(t0)| = 1`` (`pmp.BoundaryProblem`'s ``normalise``).

Control. With the shadow, thrust and flow carry the fraction of the Sun seen, ``nu``:
``H = h0 + nu (a·u + beta |u|)`` with ``a`` the primer vector of the engine lit and ``beta =
-lam_m T / c``. Wherever ``nu > 0`` the maximiser is ``u = a / |a|`` at full throttle: ``|a| + beta
> 0`` always in minimum time (``lam_m' = -dH/dm = nu T |a| / m^2 > 0`` with ``lam_m(t_f) = 0``, so
``lam_m < 0`` and ``beta > 0`` before the end). In the umbra the thrust does nothing; the direction
is still the lit primer's (`fuel.steering_model`): continuous, so the flow stays smooth there.

Start and path (`solve`):

1. from an ``init`` solution's costate estimate (`auto` runs the MLM first), shot at once on the
   full forces: when the direct answer is close, that is all;
2. else the same problem without the forces (two bodies and J2: the ``mee_time`` chain of
   `mee_general`, with its global search over revolutions), then a continuation in ``sigma`` from 0
   to 1 along the blended flow ``f_sigma = f_2body + sigma (f_forces - f_2body)``: the Gauss
   equations and the mass flow are linear in the accelerations and in ``nu``, so this is exactly the
   perturbations and the shadow's loss scaled by ``sigma``. The mass costate of the two-body
   extremal, which the twin does not carry, is one flight: nothing else depends on it, and
   ``lam_m(t_f)`` is ``lam_m(t0)`` plus an integral independent of it.
3. the end point shot again at the file's tolerance on the full forces.

Variables are canonical (length ``Lu``: the target ``p``, else the initial one; time
``Tu = sqrt(Lu^3 / mu)``; mass ``m0``), as in `lowthrust.indirect.fuel`.
"""

from __future__ import annotations

import dataclasses
import math
import time

import jax
import jax.numpy as jnp
import numpy as np

from .._jax import jacfwd_chunked
from ..flight import target_residuals
from ..problem import Problem
from ..solution import Solution, Status, verify_solution
from .continuation import pseudo_arclength
from .fuel import CHUNK, bang_law, canonical_units, steering_model
from .options import make_integrator, read_options
from .pmp import BoundaryProblem, scaled_model
from .shooting import ShootingResult, newton_gd

MASS = 6
#: a stop of a shooting at the file's tolerance this close to it is the extremal (`mee.CROSS_CHECK_ACCEPT`)
ACCEPT = 1e-9
#: Under a conical shadow the costate equations hold ``d nu / dx``, which has a square-root cusp at
#: the penumbra's edges (the disks' overlap grows as the 3/2 power of the depth), so the flights'
#: residual is noisier than without a shadow. Measured on a 1.6-revolution GTO raise (4 N, two
#: eclipses): Newton stops at |r| = 1e-10 - 1e-9 at rtol 1e-12 (the file's tolerance 1e-12 is not
#: reached); the paths fly at SHADOW_RTOL (at the continuation's 1e-9 the residual was noisy at 1e-7,
#: measured before the shadow's edges were fixed: `shadow._partial`). The end tries the file's rtol,
#: then coarser ones down to SHADOW_RTOL where a flight fails, and takes a stop at the flight's noise
#: floor (at most NOISE_FLOOR, with SHADOW_PATIENCE iterations without halving |r|) as the extremal:
#: the answer is re-flown with the exact shadow and verified after.
SHADOW_RTOL = 1e-10
NOISE_FLOOR = 1e-6
SHADOW_PATIENCE = 10
#: the smoothed shadows the path goes through (`shadow.Conical.smoothing`, a fraction of the
#: penumbra's width): the continuation in the forces at the first, then a continuation in
#: ``ln eps`` to the second, then the exact shadow. Why a continuation and not Newton at each
#: tenth: on a 39-revolution GTO -> GEO (2030-06-21, 1 N) Newton from 0.1 at 0.01 stalled at
#: |r| = 3.2e-3 (t_f moved by 0.11 h), where on a 1.6-revolution raise it converged.
SMOOTHING = (1e-1, 1e-3)
#: the first step of the continuation in ln(smoothing) (a factor 1.65), its largest move in ln eps (a
#: factor 10) and its largest arclength (as for the forces' share below)
LOG_EPS_STEP, LOG_EPS_MAX_STEP, LOG_EPS_MAX_ARC = 0.5, math.log(10.0), 8.0
#: Newton iterations of the polish at the smoothing path's end, on the full flight
SMOOTH_POLISH_ITERATIONS = 12
#: Newton iterations of the direct start (the MLM's costates on the full forces) before the path is taken
DIRECT_START_ITERATIONS = 25
#: the first and the largest step of the continuation in the forces: the arclength in ``(z, sigma)``
#: and the move in ``sigma`` (`continuation.pseudo_arclength`'s ``max_tau_step``). Why both: on the
#: 39-revolution GTO -> GEO the final time moves about 6 canonical units over sigma in [0, 1], so an
#: arclength of 0.5 is 0.08 in sigma, and the path crawled (tau = 0.27 after 63 steps of a minute each,
#: every predictor already on the path: no corrector iteration)
SIGMA_STEP, SIGMA_MAX_STEP, SIGMA_MAX_MOVE = 0.1, 8.0, 0.25
#: the path's flights and corrector (`ForcedTimeTransfer.fit_path_to`): the start's residual at most
#: PATH_NOISE of the corrector's tolerance, the rtol tightened down to PATH_RTOL_MIN for it, else the
#: tolerance PATH_TOL_MARGIN times that residual
PATH_NOISE, PATH_RTOL_MIN, PATH_TOL_MARGIN = 0.1, 1e-11, 20.0


def supports(problem: Problem) -> bool:
    from .mee_general import TIME_TARGETS

    forces = getattr(problem, "forces", None)
    if problem.model.name != "mee" or forces is None:
        return False
    shadow = forces.model.shadow
    return (problem.objective.name == "final_time" and problem.final.free
            and all(q in TIME_TARGETS for q in problem.targets)
            and (shadow is None or not shadow.jumps))  # a cylindrical shadow's jumps: not flown by the extremal


def smoothed(model, eps: float):
    """``model`` with its conical shadow smoothed by ``eps`` (`shadow.Conical.smoothing`; 0 or no
    shadow: ``model`` itself)."""
    from ..models.mee import general_model

    forces = model.forces
    if not eps or forces.shadow is None or not hasattr(forces.shadow, "smoothing"):
        return model
    return general_model(dataclasses.replace(forces, shadow=dataclasses.replace(forces.shadow, smoothing=eps)))


def traced_smoothing(model):
    """``model`` with its conical shadow smoothed by the last entry of its constants (traced)."""
    from ..models.mee import general_model

    forces = model.forces
    return general_model(dataclasses.replace(forces, shadow=dataclasses.replace(forces.shadow, smoothing_in_k=True)))


def two_body_problem(problem: Problem) -> Problem:
    """The same problem without ``[forces]``: two bodies and J2 (the file's ``j2``)."""
    from ..models.mee import MEE

    return dataclasses.replace(problem, model=MEE, forces=None)


def with_dark_time(model, nu):
    """``model`` with one more state, the time spent in the shadow, ``q' = 1 - nu(s, x, k)``: nothing
    depends on it (its costate is 0), but the adaptive step control sees it. Why: along the
    continuation in the forces, at ``sigma = 0`` the shadow is in the flow only as ``0 * (its
    effect)``, so the steps (884 over a 39-revolution GTO -> GEO) stepped over the eclipses and the
    flight's derivative in ``sigma`` missed them (a residual not smooth in ``sigma``: |r| = 7.4e-5,
    2.3e-3, 7.1e-4 at 1e-4, 1e-3, 1e-2)."""
    def rhs(s, x, u, k):
        return jnp.concatenate([model.rhs(s, x[:-1], u, k), jnp.reshape(1.0 - nu(s, x[:-1], k), (1,))])

    return dataclasses.replace(model, rhs=rhs, state_names=(*model.state_names, "dark_time"),
                               name=model.name + "[dark time]")


def blended(full, base):
    """The model whose rhs is ``f_base + sigma (f_full - f_base)``, ``sigma`` the last entry of ``k``
    (traced: one compiled flow for the whole path); both models read the rest of ``k``."""
    def rhs(t, x, u, k):
        sigma, kk = k[-1], k[:-1]
        fb = base.rhs(t, x, u, kk)
        return fb + sigma * (full.rhs(t, x, u, kk) - fb)

    return dataclasses.replace(full, rhs=rhs, name=full.name + "[blended]")


class ForcedTimeTransfer:
    """The minimum-time BVPs of one ``mee`` problem under forces as jitted functions of ``(z, sigma)``:
    ``z = (lam(t0) (7), t_f, lam0)`` in canonical units; ``sigma`` the share of the forces (1: the
    file's)."""

    def __init__(self, problem: Problem, opts, smoothing: float = 0.0):
        from ..models.mee import MEE

        self.problem, self.opts, self.smoothing = problem, opts, smoothing
        k = np.asarray(problem.k, float)
        Lu, Tu, Mu, self.D = canonical_units(problem)
        self.Lu, self.Tu, self.Mu = Lu, Tu, Mu
        self.S = Tu
        self.k = jnp.asarray(k)
        self.x0 = jnp.asarray(problem.x0 / self.D)
        self.s0 = float(problem.s0 / Tu)
        self.m = sum(c.size for c in problem.conditions)
        D = jnp.asarray(self.D)
        self._g = lambda s, x: target_residuals(problem, D * x, self.k)
        full = smoothed(problem.model, smoothing)
        self.full = scaled_model(full, self.D, self.S)
        self.steer = scaled_model(steering_model(full), self.D, self.S)
        self.blend = scaled_model(blended(full, MEE), self.D, self.S)
        self.steer_blend = scaled_model(blended(steering_model(full), MEE), self.D, self.S)
        if problem.model.forces.shadow is not None:  # the path's flights count the time in the shadow
            forces, D, S, nk = full.forces, jnp.asarray(self.D), self.S, len(k)

            def nu(s, x, kk):
                xp = D * x
                return forces.illumination(S * s, xp[:5], xp[5], kk[:nk])

            self.blend, self.steer_blend = with_dark_time(self.blend, nu), with_dark_time(self.steer_blend, nu)
        self.shadowed = problem.model.forces.shadow is not None
        if self.shadowed and hasattr(problem.model.forces.shadow, "smoothing"):  # the path in ln(smoothing)
            soft = traced_smoothing(problem.model)
            self.soft, self.steer_soft = scaled_model(soft, self.D, self.S), scaled_model(steering_model(soft),
                                                                                          self.D, self.S)
        path_rtol = min(opts["continuation_rtol"], SHADOW_RTOL) if self.shadowed else opts["continuation_rtol"]
        self.rtol = opts["rtol"]
        self.integrator = self._integrator(opts["rtol"])
        self.path_rtol = path_rtol
        self.coarse_integrator = self._integrator(path_rtol)
        corrector = opts["continuation_corrector_tolerance"]
        self.path_tol = max(corrector, NOISE_FLOOR) if self.shadowed else corrector
        self._jit = {}

    def _integrator(self, rtol):
        return make_integrator({**self.opts, "rtol": rtol, "atol": rtol})

    def end_rtols(self):
        """The tolerances the end is shot at, in turn: the file's, then (under a shadow) coarser
        ones down to SHADOW_RTOL (module constant's comment)."""
        out = [self.opts["rtol"]]
        while self.shadowed and out[-1] * 10 <= SHADOW_RTOL * 1.0001:
            out.append(out[-1] * 10)
        return out

    def at_rtol(self, rtol):
        """This transfer with the end's integration at ``rtol`` (the compiled functions anew)."""
        other = ForcedTimeTransfer.__new__(ForcedTimeTransfer)
        other.__dict__.update(self.__dict__)
        other.integrator = self._integrator(rtol)
        other.rtol, other._jit = rtol, {}
        return other

    @property
    def path_size(self) -> int:
        """Unknowns of the continuation's problem: ``lam`` (7, and the dark time's), ``t_f``, ``lam0``."""
        return self.blend.n_state + 2

    def path_end(self, z) -> np.ndarray:
        """The continuation's unknowns as the file's problem's (the dark time's costate, 0, dropped)."""
        z = np.asarray(z, float)
        if len(z) == 9:
            return z
        lam = z[:7]
        c = 1.0 / np.linalg.norm(lam)
        return np.concatenate([c * lam, [z[-2], c * z[-1]]])

    def with_smoothing(self, eps):
        return ForcedTimeTransfer(self.problem, self.opts, eps).fly_paths_as(self)

    def fly_paths_as(self, other):
        """This transfer's paths flown at ``other``'s rtol and corrector tolerance (`fit_path_to`)."""
        if self.path_rtol != other.path_rtol:
            self._coarse_at(other.path_rtol)
        self.path_tol = other.path_tol
        return self

    def _coarse_at(self, rtol):
        self.path_rtol, self.coarse_integrator = rtol, self._integrator(rtol)
        self._jit = {key: f for key, f in self._jit.items() if not key[1]}

    def fit_path_to(self, start):
        """The path's flights as fine as its start asks: ``start(self) -> z0`` (an extremal at
        ``sigma = 0``, its mass costate from this transfer's coarse flight) flown at the path's rtol
        must leave a residual at most PATH_NOISE of the corrector's tolerance, else the rtol is
        tightened (by the powers of 10 the residual asks for, down to PATH_RTOL_MIN), and where even
        that flight is noisier the tolerance rises to PATH_TOL_MARGIN times its residual. Returns
        ``z0``. Why: the corrector cannot converge below the flight's own error. Without the shadow
        (the Sun and the Moon only) the 39-revolution GTO -> GEO flown at 1e-9 missed its two-body
        extremal by 1.1e-6 against a tolerance of 1e-8: every step was refused down to 1e-6 of
        arclength; with the shadow, at 1e-10, by 1.5e-7 against 1e-6: 5 - 9 corrector iterations a step."""
        res, _ = self.functions("forces", True)
        self.path_fit = []
        while True:
            z0 = np.asarray(start(self), float)
            r, _ = res(jnp.asarray(z0), jnp.asarray(0.0))
            noise = float(np.max(np.abs(np.asarray(r))))
            self.path_fit.append({"rtol": self.path_rtol, "start_residual": noise})
            if not np.isfinite(noise) or noise <= PATH_NOISE * self.path_tol or self.path_rtol <= PATH_RTOL_MIN:
                break
            # the flight's error goes with its rtol: one recompilation to the power of 10 that should do
            shrink = 10.0 ** min(-1.0, math.floor(math.log10(PATH_NOISE * self.path_tol / noise)))
            self._coarse_at(max(float(f"{self.path_rtol * shrink:.6g}"), PATH_RTOL_MIN))
            res, _ = self.functions("forces", True)
        if np.isfinite(noise):
            self.path_tol = max(self.path_tol, PATH_TOL_MARGIN * noise)
        return z0

    def bp(self, sigma=None, coarse=False, end=1.0, log_eps=None) -> BoundaryProblem:
        """The BVP at the share ``sigma`` of the forces (traced; None: the file's forces, not blended),
        or on the file's forces with the shadow smoothed by ``exp(log_eps)`` (traced)."""
        x0, g = self.x0, self._g
        if log_eps is not None:
            model, steer = self.soft, self.steer_soft
            k = jnp.concatenate([self.k, jnp.reshape(jnp.exp(jnp.asarray(log_eps, float)), (1,))])
        elif sigma is None:
            model, steer, k = self.full, self.steer, self.k
        else:
            model, steer = self.blend, self.steer_blend
            k = jnp.concatenate([self.k, jnp.reshape(jnp.asarray(sigma, float), (1,))])
            if model.n_state > 7:  # the time in the shadow rides along (`with_dark_time`)
                x0 = jnp.concatenate([self.x0, jnp.zeros(1)])

                def g(s, x):
                    return self._g(s, x[:7])
        return BoundaryProblem(model=model, k=k, s0=self.s0, x0=x0, control_law=bang_law(steer, 1.0),
                               terminal=g, m=self.m, end=end, free_end=True, phi=lambda s, x: s,
                               running_cost=False, normalise=True, transversality=self.opts["transversality"],
                               integrator=self.coarse_integrator if coarse else self.integrator)

    def functions(self, path, coarse: bool):
        """``(res, rj)``: ``res(z, p) -> (r, aux)``, ``rj(z, p) -> (r, Jz, Jp, aux)`` with ``p`` the
        path's parameter: ``sigma`` on the path ``"forces"``, ``ln(smoothing)`` on ``"smoothing"``,
        ignored on None (the file's forces)."""
        key = (path, coarse)
        if key in self._jit:
            return self._jit[key]
        nz = self.path_size if path == "forces" else 9

        def res(z, p):
            if path == "forces":
                return self.bp(p, coarse).residual_aux(z)
            return self.bp(None, coarse, log_eps=p if path == "smoothing" else None).residual_aux(z)

        def full(zs):
            r, aux = res(zs[:nz], zs[nz])
            return r, (r, aux)

        jac = jacfwd_chunked(full, chunk=CHUNK, has_aux=True)

        def rj(z, sigma):
            J, (r, aux) = jac(jnp.concatenate([z, jnp.reshape(sigma, (1,))]))
            return r, J[:, :nz], J[:, nz], aux

        out = (jax.jit(res), jax.jit(rj))
        self._jit[key] = out
        return out

    def shoot(self, z0, *, tol=None, max_iter=None, coarse=False, progress=None) -> ShootingResult:
        """Newton on the file's forces (sigma = 1)."""
        res, rj = self.functions(None, coarse)
        one = jnp.asarray(1.0)

        def rjz(z):
            r, Jz, _, aux = rj(jnp.asarray(z), one)
            return r, Jz, aux

        return newton_gd(rjz, z0, residual=lambda z: res(jnp.asarray(z), one), tol=tol or self.opts["tolerance"],
                         max_iter=max_iter or self.opts["max_iterations"], progress=progress,
                         floor=NOISE_FLOOR if self.shadowed else (None if tol else ACCEPT),
                         patience=SHADOW_PATIENCE if self.shadowed else None)

    def continuation(self, z0, progress=None):
        """From the two-body extremal ``z0`` (sigma = 0) to the file's forces (sigma = 1)."""
        return self._follow("forces", z0, 0.0, 1.0, SIGMA_STEP, SIGMA_MAX_STEP, SIGMA_MAX_MOVE, progress)

    def smoothing_path(self, z0, eps0, eps_end, progress=None):
        """On the file's forces, from the extremal ``z0`` with the shadow smoothed by ``eps0`` to
        ``eps_end``, by arclength in ``ln eps``."""
        return self._follow("smoothing", z0, math.log(eps0), math.log(eps_end), LOG_EPS_STEP, LOG_EPS_MAX_ARC,
                            LOG_EPS_MAX_STEP, progress)

    def _follow(self, path, z0, p0, p_end, step, max_step, max_move, progress):
        res, rj = self.functions(path, True)

        def F(z, sigma):
            r, Jz, Js, aux = rj(jnp.asarray(z), jnp.asarray(sigma, float))
            return np.asarray(r), np.asarray(Jz), np.asarray(Js), aux

        def R(z, sigma):
            r, aux = res(jnp.asarray(z), jnp.asarray(sigma, float))
            return np.asarray(r), aux

        return pseudo_arclength(F, np.asarray(z0, float), p0, p_end, res=R, step=step, max_step=max_step,
                                max_tau_step=max_move, tol=self.path_tol,
                                max_steps=self.opts["continuation_max_steps"], progress=progress,
                                label=path)

    # -- starts
    def from_estimate(self, estimate: dict, end: float) -> np.ndarray:
        """Unknowns from a costate estimate (SI, ``lam0 = -1`` on the final time in seconds)."""
        return self.bp(None).layout.unknowns_from_costates(estimate, end, state_scale=self.D, objective_scale=self.Tu,
                                                          s_scale=self.S)

    def from_two_body(self, sol: Solution) -> np.ndarray:
        """Unknowns at sigma = 0 from the two-body chain's answer (its time form's shooting unknowns
        ``(lam(6), s_f, lam0)`` in its own scales; `mee_general.in_mee` keeps them): the elements'
        and the longitude's costates in these scales, the mass costate from one flight."""
        ex = sol.extra
        z_t = np.asarray(ex["shooting_unknowns"], float)
        Dt, St = np.asarray(ex["state_scale"], float), float(ex["s_scale"])
        lam_si = z_t[:6] * St / Dt  # with lam0 = z_t[7]: the pair scales together (module `pmp`)
        n = self.blend.n_state  # the dark time's costate, if any, is 0
        lam = np.concatenate([lam_si * self.D[:6] / self.S, np.zeros(n - 6)])
        end = float(z_t[6]) * St / self.S
        z = np.concatenate([lam, [end, float(z_t[7])]])
        res, _ = self.functions("forces", True)
        _, aux = res(jnp.asarray(z), jnp.asarray(0.0))
        z[MASS] = -float(aux["zf"][n + MASS])  # lam_m(t_f) = lam_m(t0) + an integral that does not depend on it
        c = 1.0 / np.linalg.norm(z[:n])
        z[:n] *= c
        z[-1] *= c
        return z

    def hours(self, aux) -> float:
        return float(aux["s_f"]) * self.S / 3600.0

    def admissible(self, r: ShootingResult, accept=0.0) -> bool:
        solved = r.converged or (accept > 0 and r.residual_norm <= accept)
        return solved and float(r.z[8]) < 0 and float(r.z[7]) > self.s0


def solve(problem: Problem, *, init=None, progress=print, **overrides) -> Solution:
    from . import mee, mee_general
    from .output import build_solution

    t0 = time.perf_counter()
    say = progress or (lambda *a: None)
    opts = read_options(problem, overrides)
    tr = ForcedTimeTransfer(problem, opts)
    shadowed = tr.shadowed and hasattr(problem.model.forces.shadow, "smoothing")
    log = {"seconds": {}}
    z = None
    est = init.extra.get("costate_estimate") if init is not None else None
    if est and init.model == "mee" and est.get("values"):
        z0 = tr.from_estimate(est, float(init.independent["end"]))
        t = time.perf_counter()
        r = tr.shoot(z0, tol=opts["continuation_corrector_tolerance"], coarse=True, max_iter=DIRECT_START_ITERATIONS)
        log["seconds"]["direct_start"] = time.perf_counter() - t
        say(f"indirect/forces: from the direct answer's costates on the full forces: {r.status}, "
            f"|r| = {r.residual_norm:.1e}")
        log["direct_start"] = {"status": r.status, "residual": float(r.residual_norm)}
        if tr.admissible(r, accept=NOISE_FLOOR if tr.shadowed else 0.0):
            z, log["start"] = r.z, "the direct answer's costates"
    if z is None:
        say("indirect/forces: the two-body extremal first (two bodies and J2), then the forces by continuation")
        t = time.perf_counter()
        tb = mee_general.solve(two_body_problem(problem), init=init,
                               progress=(lambda m: say(f"  two bodies: {m}")) if progress else None, **overrides)
        log["seconds"]["two_body"] = time.perf_counter() - t
        log["two_body"] = {"status": tb.status.value, "final_time_hours": float(tb.objective["value"]) / 3600.0}
        if "shooting_unknowns" not in tb.extra:
            return _failure(problem, f"no two-body extremal to start from ({tb.status.value}: {tb.message})", t0, log)
        t = time.perf_counter()
        levels = SMOOTHING if shadowed else (0.0,)
        ptr = tr.with_smoothing(levels[0]) if levels[0] else tr
        z_start = ptr.fit_path_to(lambda t: t.from_two_body(tb))
        say(f"indirect/forces: the path flown at rtol {ptr.path_rtol:g}, its corrector to {ptr.path_tol:.1e} (the "
            "start's residual " + ", ".join(f"{f['start_residual']:.1e} at {f['rtol']:g}" for f in ptr.path_fit) + ")")
        log["path_tolerances"] = {"rtol": ptr.path_rtol, "corrector": ptr.path_tol, "tried": ptr.path_fit}
        path = ptr.continuation(z_start, progress=lambda m: say(f"  {m}"))
        log["seconds"]["continuation"] = time.perf_counter() - t
        log["continuation"] = {"status": path.status, "steps": path.steps, "rejected": path.rejected,
                               "folds": len(path.folds), "shadow_smoothing": levels[0]}
        say("indirect/forces: continuation in the forces" + (f" (the shadow smoothed by {levels[0]:g})" if levels[0]
                                                              else "") + f": {path.status} ({path.steps} steps, "
            f"{path.rejected} refused), t_f = {tr.hours(path.aux):.6f} h")
        if not path.reached:
            return _failure(problem, f"the continuation in the forces stopped ({path.status}: {path.message})", t0,
                            log)
        z, log["start"] = tr.path_end(path.z), "the two-body extremal, continued in the forces"
        if shadowed:  # the smoothed shadow tightened towards the exact one, flown as the path was
            tr.fly_paths_as(ptr)
            t = time.perf_counter()
            sp = tr.smoothing_path(z, levels[0], levels[-1], progress=lambda m: say(f"  {m}"))
            log["seconds"]["smoothing"] = time.perf_counter() - t
            reached = float(np.exp(sp.tau))
            log["smoothing"] = {"status": sp.status, "steps": sp.steps, "rejected": sp.rejected,
                                "from": levels[0], "to": levels[-1], "reached": reached}
            say(f"indirect/forces: continuation in the shadow's smoothing: {sp.status} ({sp.steps} steps, "
                f"{sp.rejected} refused), at {reached:.3g}, t_f = {tr.hours(sp.aux):.6f} h")
            z = sp.z  # the exact shadow is shot from the last smoothing reached
            # the path's points hold |r| <= NOISE_FLOOR on the coarse flight; polished at the file's
            # tolerance first (the 1.6-revolution raise: the exact shadow's Newton from the path's end
            # stalled at |r| = 5e-7, re-flown 2.5e-8 at p)
            t = time.perf_counter()
            pol = tr.with_smoothing(reached).shoot(z, max_iter=SMOOTH_POLISH_ITERATIONS)
            log["seconds"]["smoothing_polish"] = time.perf_counter() - t
            log["smoothing_polish"] = {"status": pol.status, "residual": float(pol.residual_norm)}
            say(f"indirect/forces: at the smoothing {reached:.3g}, integration rtol {tr.rtol:g}: {pol.status}, "
                f"|r| = {pol.residual_norm:.1e}")
            if np.isfinite(pol.residual_norm) and pol.status != "integration_failed":
                z = pol.z
    t = time.perf_counter()
    for rtol in tr.end_rtols():
        end = tr if rtol == tr.rtol else tr.at_rtol(rtol)
        r = end.shoot(z)
        say(f"indirect/forces: on the file's forces, integration rtol {rtol:g}: {r.status}, |r| = "
            f"{r.residual_norm:.1e}" + (f", t_f = {tr.hours(r.aux):.6f} h" if np.isfinite(r.residual_norm) else ""))
        if r.status != "integration_failed" and np.isfinite(r.residual_norm):
            break
    tr = end
    log["seconds"]["final_shooting"] = time.perf_counter() - t
    log["end_rtol"] = tr.rtol
    bp = tr.bp(None)
    x_f = np.asarray(r.aux["zf"][:7]) * tr.D
    revolutions = (float(x_f[5]) - float(problem.x0[5])) / (2 * math.pi)
    sol = build_solution(problem, bp, r, state_scale=tr.D, s_scale=tr.S, control_tol=opts["control_tolerance"],
                         n_max=mee.sample_cap(problem, opts, revolutions), message=r.message,
                         wall_time=time.perf_counter() - t0,
                         extra={"final_time_hours": tr.hours(r.aux), "revolutions": revolutions, "chain": log,
                                "canonical_units": {"Lu": tr.Lu, "Tu": tr.Tu, "Mu": tr.Mu}})
    accept = NOISE_FLOOR if tr.shadowed else ACCEPT
    if not tr.admissible(r, accept=accept):
        sol = sol.with_(status=Status.NOT_CONVERGED if r.converged else sol.status,
                        message=f"no normal extremal on the file's forces ({r.status}, |r| = {r.residual_norm:.1e})")
    elif not r.converged:
        sol = sol.with_(status=Status.CONVERGED, message=f"{r.status} at |r| = {r.residual_norm:.1e} <= {accept:g} "
                                                         f"(the floor of the flight at rtol {tr.rtol:g})")
    return sol.with_(verification=verify_solution(sol), wall_time=time.perf_counter() - t0)


def _failure(problem, message, t0, log):
    from ..solvers import fly_problem

    sol = fly_problem(problem)
    return sol.with_(status=Status.NOT_CONVERGED, method="indirect", message=message,
                     wall_time=time.perf_counter() - t0, extra={**sol.extra, "chain": log})


__all__ = ["ForcedTimeTransfer", "blended", "solve", "supports", "two_body_problem"]
