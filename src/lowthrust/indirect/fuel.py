r"""Minimum fuel, exactly: the maximum principle on the general model ``mee`` with a smoothing
homotopy down to the bang-bang optimum.

Problem. ``min m(t0) - m(tf)`` at a fixed ``tf``, the model ``mee`` (state ``x = (p, ex, ey, ix,
iy, l, m)``, control ``u`` with ``|u| <= 1``: throttle ``eta = |u|``, direction ``d = u / |u|``),
terminal conditions from the file (a rendezvous fixes the six elements, ``l`` absolute; the mass
is free, so ``lam_m(tf) = 0`` by the generic transversality of `pmp.BoundaryProblem`).

Smoothing (Bertrand & Epenoy's logarithmic barrier). The cost is written as the running cost
``L = (T/c) (eta - eps ln(eta (1 - eta)))``; at ``eps = 0`` it is the propellant flow. The
Hamiltonian (maximum form, ``lam0 = -1``) is affine in ``u`` apart from ``|u|``:
``H = lam·f(0) + eta a·d + eta beta - L(eta)``, with ``a = ∂(lam·f)/∂u (u = 0)`` (the primer
vector ``B^T lam_el T/m``; the model's ``|u|`` has a zero derivative at 0) and ``beta`` the
coefficient of ``|u|`` in ``lam·f`` (``-lam_m T/c``), both read off the model's own rhs by AD, so
no equation is retyped. The maximiser: ``d = a / |a|`` and, with the switching function
``rho = 1 - (|a| + beta) / kappa`` (``kappa = T/c``: thrust where ``rho < 0``),

    eta = 2 eps / (rho + 2 eps + sqrt(rho^2 + 4 eps^2))

(smooth for ``eps > 0``; ``eta -> 1`` where ``rho < 0`` and ``0`` where ``rho > 0`` as ``eps -> 0``).
The quadratic barrier (``psi = eta (1 - eta)``, throttle ``clip((eps - rho) / (2 eps), 0, 1)``,
with corners) is the option ``smoothing_barrier = "quadratic"``; the default is the logarithmic
one, whose law is smooth, so the corrector's Newton iterations stay quadratic along the path
(docs/indirect-fuel.md has the comparison, measured by ``benchmarks/fuel_speed.py``).

The chain (`solve`), run by the generic `chain.run_chain` on strategy objects configured here:
the starts `TargetContinuation`, `InitCostates`, `MultiStart`, `TimeOfFlightStart`, the path `SmoothingPath`, the finish
`BangBangFinish`.

1. a start: the exact costates of an ``init`` that is an indirect answer of the same flight to
   other targets (an arrival without its v-infinity bound), shot to its own end and continued to
   the file's targets (`TargetContinuation`); else the costates of an ``init`` solution (the
   MLM's discrete adjoint in the longitude form, converted to time,
   `lowthrust.solution.build.costates_in_time_form`), shot at the first smoothing of 1e-3,
   1e-2, 1e-1, ``smoothing_start`` that converges (a direct solution is nearly bang-bang), each
   attempt from the best point of the ones before, on the coarse flight
   (``continuation_rtol``) and finished on the full one when it ends at the coarse flight's noise
   floor (below ``FLOOR_POLISH``; over many revolutions that floor is above the corrector's
   tolerance); where none converges, the estimate rescaled (`rescaled_estimates`: its
   switching function's level moved), screened at once and the best polished; else a vectorised
   multi-start of random costates at ``smoothing_start`` (all flown at once, the best solved by
   Newton); else that multi-start at ``time_of_flight_start`` times the time of flight, its
   homotopy there to ``TOF_SMOOTHING`` and a continuation back to the file's time of flight;
2. the homotopy down to ``eps_end <= 1e-6`` in ``ln eps`` (`FuelTransfer.homotopy`: a tangent
   predictor, a secant corrector from its Jacobian (Newton where that does not converge), steps
   that grow when the corrector is quick and shrink when it is not);
3. the bang-bang solve: the switching structure read off the last smoothed extremal (the
   zero-crossings of ``rho`` on dense samples, each located again on finer grids inside its bracket:
   `FuelTransfer.switch_structure`), then the exact problem with
   ``eta`` in ``{0, 1}`` flown arc by arc, the switch times unknowns with ``rho(t_j) = 0`` as their
   equations (so they are located to the integrator's tolerance), and a check that ``rho`` has no
   other sign change and the right sign on every arc.

Variables are canonical: length ``Lu`` (the target ``p``, else the initial one), time
``Tu = sqrt(Lu^3/mu)``, mass ``m0``, through `pmp.scaled_model` (the equations stay the model's).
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
from ..solution.build import free_parameters, problem_record, targets_of
from .chain import PathEnd, run_chain
from .continuation import pseudo_arclength
from .options import make_integrator, read_options
from .pmp import BoundaryProblem, scaled_model
from .shooting import ShootingResult, broyden, newton_gd

# tangents per forward pass of this flow's Jacobians: with the mass and its costate the extremal flow
# has 15 components, and 4 tangents of it make the integrator's loop bodies too large for XLA's
# small-loop path (`lowthrust._env`); 3 stay within it. Measured (corrector Jacobian, 7 tangents,
# compiled, `continuation_rtol`): GTO -> GEO 1 N fuel, 1137 steps, 3.2 - 4.8 s at 4 -> 0.39 - 0.67 s
# at 3; the 2-rev Earth -> Venus rendezvous (55 steps) 52 - 54 ms either way.
CHUNK = 1
# the mass in the state of the model mee (p, ex, ey, ix, iy, l, m)
MASS = 6
# secant (Broyden) iterations of the homotopy's corrector before Newton takes over (`FuelTransfer.correct`)
SECANT_ITERATIONS = 8
# the homotopy's step grows after a corrector of at most QUICK_CORRECTOR iterations and shrinks after
# one of more than SLOW_CORRECTOR (secant iterations: a quick one takes 3 - 5 where Newton takes 2 - 3)
QUICK_CORRECTOR, SLOW_CORRECTOR = 5, 8
# the smoothing at which the time-of-flight start continues back to the file's time (`TimeOfFlightStart`)
TOF_SMOOTHING = 1e-2
# what an exact answer's ``extra["costates0"]`` are (`_solution`, read back by `exact_costates`)
EXACT_UNITS = "canonical (Lu, Tu, Mu), lam0 = -1 on fuel / Mu"
# Newton iterations for an exact extremal's costates shot to its own end, and the smoothings tried in
# turn for the continuation to the file's targets (`TargetContinuation`)
EXACT_START_ITERATIONS = 25
TARGET_SMOOTHINGS = (1e-2, 1e-1, 1e-3)
TARGET_STEPS = 120
# a coarse start attempt that ends below this residual is finished at the full tolerance (`solve`)
FLOOR_POLISH = 1e-4
#: the rescaled estimates of a direct solution's costates (`rescaled_estimates`): the factors of
#: the costates, the shifts of the mass costate, the smoothings they are screened at in turn and
#: how many of the screen's best are polished by Newton
RESCALE_FACTORS = tuple(float(c) for c in np.geomspace(0.1, 3.0, 15))
RESCALE_SHIFTS = tuple(float(d) for d in np.linspace(-0.5, 0.5, 11))
RESCALE_SMOOTHINGS = (1e-2, 1e-1)
RESCALE_POLISH = 4
# the smoothing homotopy hands over to the bang-bang solve once its step in ln eps is below
# STALL_FRACTION of the first at a smoothing of at most HANDOVER_EPS (`FuelTransfer.homotopy`)
HANDOVER_EPS, STALL_FRACTION = 1e-3, 0.01
# a bang-bang solve with more switches than this prints its iterations (each is many flights)
LONG_BANG_BANG = 12
# a Newton that stops (stalled or out of iterations) below this residual without reaching its tolerance
# has met the flight's own noise floor: the adaptive flight's residual is not smooth below it. GTO ->
# GEO (55.6 revolutions, rtol 1e-12) at eps = 3.7e-4: 1e-5 -> 1.2e-8 in two Newton iterations, then
# 1e-8 - 2e-7 for ten more. Accepted (and said) up to the shared verifier's target tolerance.
NOISE_FLOOR_TOL = 1e-6
# the bang-bang Newton stops when |r| has not halved in this many iterations (GTO -> GEO: 3.3e-2 ->
# 3.5e-9 in three iterations, then 40 more between 5e-10 and 1e-8)
BANG_BANG_PATIENCE = 6
# the bang-bang control's samples per radian of true longitude at least, on every arc (`_solution`)
SAMPLES_PER_RADIAN = 48


@dataclasses.dataclass
class Homotopy:
    """Where the smoothing homotopy got: the extremal ``z`` at ``eps``, the accepted steps."""

    z: np.ndarray
    eps: float
    aux: dict
    path: list = dataclasses.field(default_factory=list)
    steps: int = 0
    refused: int = 0
    reached: bool = False
    handover: bool = False  # ended early below HANDOVER_EPS: the bang-bang solve takes over from here
    noise_floor: float = 0.0  # the largest residual a corrector was accepted at for the flight's noise (0: none)
    message: str = ""


BARRIERS = ("log", "quadratic")


def full_flow(model):
    """``w(t, x, k)``: the propellant flow [kg/s] at full throttle, read off the model's own mass
    equation (``-dm/dt`` at ``|u| = 1``): ``T/c``, times the fraction of the Sun seen ``nu`` under
    a shadow (no power, no thrust, no flow)."""
    e1 = jnp.zeros(model.n_control).at[0].set(1.0)

    def w(t, x, k):
        return -model.rhs(t, x, e1, k)[MASS]

    return w


def smoothed_cost(eps, barrier="log", model=None):
    """``L(t, x, u, k) = w (|u| - eps psi(|u|))`` (physical units, kg/s), ``w`` the full-throttle
    propellant flow of ``model`` (`full_flow`; ``T/c`` without one or without a shadow), with
    ``psi = ln(eta (1 - eta))`` (``log``) or ``eta (1 - eta)`` (``quadratic``); for ``eps = 0`` (a
    number) the propellant flow ``w |u|`` itself (the barrier is not finite on a bang-bang arc).
    Under a shadow the flow is ``nu T |u| / c``: thrust in the umbra costs nothing (and does nothing);
    the maximiser of the Hamiltonian is then the unshadowed one (`steering_model`)."""
    shadowed = model is not None and getattr(getattr(model, "forces", None), "shadow", None) is not None
    w = full_flow(model) if shadowed else (lambda t, x, k: k[1] / k[2])
    if isinstance(eps, (int, float)) and eps == 0:
        def L0(t, x, u, k):
            return w(t, x, k) * jnp.sqrt(jnp.sum(u * u) + 1e-300)

        return L0

    def L(t, x, u, k):
        eta = jnp.sqrt(jnp.sum(u * u) + 1e-300)
        psi = jnp.log(eta * (1.0 - eta)) if barrier == "log" else eta * (1.0 - eta)
        return w(t, x, k) * (eta - eps * psi)

    return L


def steering_model(model):
    """The model whose primer vector and switching function steer the engine: ``model`` itself,
    or under a shadow the same forces with the engine always lit (`models.mee.unshadowed`). Why:
    with the flow ``nu T |u| / c`` and the thrust ``nu T u / m``, the Hamiltonian is
    ``h0 + nu (a1·u + beta1 |u| - kappa (|u| - eps psi))``, whose maximiser is the unshadowed one's
    wherever ``nu > 0`` (a penumbra arc thrusts at ``nu``), and irrelevant in the umbra, where the
    unshadowed switching function stays defined and continuous (dividing the shadowed one by
    ``nu`` would be 0/0 there)."""
    from ..models.mee import unshadowed

    return unshadowed(model)


def primer(model, s, x, lam, k):
    """``(a, beta, h0)``: ``lam·f(u) = h0 + a·u + beta |u|`` for a model affine in ``u`` but for
    ``|u|`` (module docstring), by AD of the model's rhs."""
    def h(u):
        return jnp.dot(lam, model.rhs(s, x, u, k))

    zero = jnp.zeros(model.n_control)
    h0 = h(zero)
    a = jax.grad(h)(zero)
    na = jnp.sqrt(jnp.sum(a * a) + 1e-300)
    beta = h(a / na) - h0 - na
    return a, beta, h0


def switching_function(model, kappa):
    """``rho(s, x, lam, k) = 1 - (|a| + beta) / kappa``: thrust where it is negative."""
    def rho(s, x, lam, k):
        a, beta, _ = primer(model, s, x, lam, k)
        return 1.0 - (jnp.sqrt(jnp.sum(a * a)) + beta) / kappa

    return rho


def smoothed_law(model, kappa, eps, barrier="log"):
    """The maximiser of the smoothed Hamiltonian (module docstring): ``log``
    ``eta = 2 eps / (rho + 2 eps + sqrt(rho^2 + 4 eps^2))``; ``quadratic``
    ``eta = clip((eps - rho) / (2 eps), 0, 1)``."""
    def law(s, x, lam, k):
        a, beta, _ = primer(model, s, x, lam, k)
        na = jnp.sqrt(jnp.sum(a * a) + 1e-300)
        rho = 1.0 - (na + beta) / kappa
        if barrier == "log":
            eta = 2.0 * eps / (rho + 2.0 * eps + jnp.sqrt(rho * rho + 4.0 * eps * eps))
        else:
            eta = jnp.clip((eps - rho) / (2.0 * eps), 0.0, 1.0)
        return eta * a / na

    return law


def bang_law(model, throttle):
    """Thrust ``throttle`` (0 or 1) along the primer vector: the exact law on one arc."""
    def law(s, x, lam, k):
        a, _, _ = primer(model, s, x, lam, k)
        return throttle * a / jnp.sqrt(jnp.sum(a * a) + 1e-300)

    return law


def canonical_units(problem: Problem):
    """``(Lu, Tu, Mu, D)`` of a ``mee`` problem: length the target ``p`` (else the initial one),
    time ``sqrt(Lu^3 / mu)``, mass ``m0``; ``D`` the state's scales."""
    Lu = float(problem.targets.get("p", problem.x0[0]))
    Mu = float(problem.x0[6])
    return Lu, math.sqrt(Lu**3 / float(problem.k[0])), Mu, np.array([Lu, 1, 1, 1, 1, 1, Mu])


class FuelTransfer:
    """The smoothed minimum-fuel BVPs of one ``mee`` problem file as jitted functions of
    ``(z, p)``, ``z = lam(t0)`` (canonical units), ``p = (eps, tau)``: the smoothing and the
    Newton-homotopy parameter (the residual is ``r(z) - (1 - tau) roff``)."""

    def __init__(self, problem: Problem, opts):
        self.problem, self.opts = problem, opts
        self.barrier = opts["smoothing_barrier"]
        k = np.asarray(problem.k, float)
        thrust, ve = k[1], k[2]
        Lu, Tu, Mu, self.D = canonical_units(problem)
        self.Lu, self.Tu, self.Mu = Lu, Tu, Mu
        self.S = Tu
        self.k = jnp.asarray(k)
        self.kappa = Tu * thrust / ve / Mu  # d(cost)/d(throttle), canonical
        self.x0 = jnp.asarray(problem.x0 / self.D)
        self.s0 = float(problem.s0 / Tu)
        self.end = float(problem.final.value / Tu)
        self.m = sum(c.size for c in problem.conditions)  # residual components (a position has 3)
        D = jnp.asarray(self.D)
        self._g = lambda s, x: target_residuals(problem, D * x, self.k)
        self.integrator = make_integrator(opts)
        self.coarse_integrator = make_integrator({**opts, "rtol": opts["continuation_rtol"],
                                                  "atol": opts["continuation_rtol"]})
        self._jit = {}
        # the primer vector's and the switching function's model (`steering_model`), scaled
        self.steer = scaled_model(steering_model(problem.model), self.D, self.S)

    def smodel(self, eps):
        model = self.problem.model
        base = dataclasses.replace(model, running_cost=smoothed_cost(eps, self.barrier, model))
        return scaled_model(base, self.D, self.S, cost_scale=self.Mu)

    def bp(self, eps, coarse=False, end=None) -> BoundaryProblem:
        """The smoothed BVP at ``eps``; ``end`` (canonical, may be traced) another final time than the
        file's (`time_of_flight_continuation`)."""
        model = self.smodel(eps)
        return BoundaryProblem(model=model, k=self.k, s0=self.s0, x0=self.x0,
                               control_law=smoothed_law(self.steer, self.kappa, eps, self.barrier), terminal=self._g,
                               m=self.m,
                               end=self.end if end is None else end, running_cost=True,
                               transversality=self.opts["transversality"],
                               integrator=self.coarse_integrator if coarse else self.integrator)

    def bang_problem(self, throttle) -> BoundaryProblem:
        """The exact (``eps = 0``) problem flown at a constant ``throttle`` (0 or 1; may be traced)."""
        model = self.smodel(0.0)
        return BoundaryProblem(model=model, k=self.k, s0=self.s0, x0=self.x0,
                               control_law=bang_law(self.steer, throttle), terminal=self._g, m=self.m,
                               end=self.end, running_cost=True, transversality=self.opts["transversality"],
                               integrator=self.integrator)

    def functions(self, coarse=False):
        """``(res, rjp)``: ``res(z, p, roff) -> (r, aux)``, ``rjp(z, p, roff) -> (r, Jz, Jp, aux)``."""
        return self._functions(coarse)[:2]

    def corrector_jacobian(self, coarse=False):
        """``rj(z, p, roff) -> (r, Jz, aux)``: the Jacobian in ``z`` alone, for Newton's iterations
        (7 tangents, two forward passes of 4, where ``rjp``'s 9 take three)."""
        return self._functions(coarse)[2]

    def _functions(self, coarse):
        if coarse in self._jit:
            return self._jit[coarse]
        n = 7

        def res(z, p, roff):
            r, aux = self.bp(p[0], coarse).residual_aux(z)
            return r - (1.0 - p[1]) * roff, aux

        def res_aux(z, p, roff):  # the residual twice: once to differentiate, once as aux
            r, aux = res(z, p, roff)
            return r, (r, aux)

        def full(zp, roff):
            return res_aux(zp[:n], zp[n:], roff)

        jfull = jacfwd_chunked(full, chunk=CHUNK, has_aux=True)

        def rjp(z, p, roff):
            J, (r, aux) = jfull(jnp.concatenate([z, p]), roff)
            return r, J[:, :n], J[:, n:], aux

        jz = jacfwd_chunked(res_aux, chunk=CHUNK, has_aux=True)

        def rj(z, p, roff):
            J, (r, aux) = jz(z, p, roff)
            return r, J, aux

        out = (jax.jit(res), jax.jit(rjp), jax.jit(rj))
        self._jit[coarse] = out
        return out

    def time_of_flight_continuation(self, z1, factor, eps, progress=None):
        """From the extremal ``z1`` of the smoothed problem at ``factor`` times the file's time of
        flight back to the file's: `continuation.pseudo_arclength` in ``tau`` (the final time
        ``end * factor^tau``, ``tau`` from 1 to 0) at the smoothing ``eps``, full tolerance."""
        if "tof" not in self._jit:
            def res_aux(z, eps, end):
                r, aux = self.bp(eps, False, end).residual_aux(z)
                return r, (r, aux)

            jac = jacfwd_chunked(lambda ze, eps: res_aux(ze[:7], eps, ze[7]), chunk=CHUNK, has_aux=True)

            def rje(z, eps, end):
                J, (r, aux) = jac(jnp.concatenate([z, jnp.reshape(end, (1,))]), eps)
                return r, J[:, :7], J[:, 7], aux

            self._jit["tof"] = (jax.jit(lambda z, eps, end: res_aux(z, eps, end)[1]), jax.jit(rje))
        res, rje = self._jit["tof"]
        lf = math.log(factor)

        def end_of(tau):
            return self.end * math.exp(lf * tau)

        def rjp(z, tau):
            r, Jz, Je, aux = rje(jnp.asarray(z), eps, end_of(tau))
            return np.asarray(r), np.asarray(Jz), np.asarray(Je) * end_of(tau) * lf, aux

        def res_tau(z, tau):
            r, aux = res(jnp.asarray(z), eps, end_of(tau))
            return np.asarray(r), aux

        return pseudo_arclength(rjp, np.asarray(z1, float), 1.0, 0.0, res=res_tau, step=0.1, max_steps=200,
                                tol=self.opts["continuation_corrector_tolerance"], label="time of flight",
                                progress=progress)

    def target_continuation(self, z0, eps, roff, progress=None):
        """From the extremal ``z0`` of the smoothed problem whose targets are missed by ``roff``
        (the residual ``r(z) - roff``: an extremal of the same flight to the end it reached) to the
        file's targets: `continuation.pseudo_arclength` in the Newton-homotopy parameter ``tau``
        (``r(z) - (1 - tau) roff``, 0 to 1) at the smoothing ``eps``, on the coarse flight; the end
        shot again at the full tolerance. Every point of the path is an extremal: the offset moves
        the targets, not the optimality conditions (the end costate stays normal to the targets'
        manifold, whose tangent does not depend on the targets' values)."""
        res, rjp = self.functions(coarse=True)
        roff = jnp.asarray(roff, float)

        def F(z, tau):
            r, Jz, Jp, aux = rjp(jnp.asarray(z), jnp.array([eps, tau]), roff)
            return np.asarray(r), np.asarray(Jz), np.asarray(Jp)[:, 1], aux

        def R(z, tau):
            r, aux = res(jnp.asarray(z), jnp.array([eps, tau]), roff)
            return np.asarray(r), aux

        path = pseudo_arclength(F, np.asarray(z0, float), 0.0, 1.0, res=R, step=0.1, max_steps=TARGET_STEPS,
                                tol=self.opts["continuation_corrector_tolerance"], label="targets",
                                progress=progress)
        if not path.reached:
            return path, None
        return path, self.shoot(path.z, eps, tol=self.opts["continuation_corrector_tolerance"], max_iter=10)

    def shoot(self, z0, eps, tol=None, max_iter=None, coarse=False, tau=1.0, roff=None) -> ShootingResult:
        """Newton on the smoothed problem at ``eps``; with ``roff``, on ``r(z) - (1 - tau) roff``."""
        res, _ = self.functions(coarse)
        rj_z = self.corrector_jacobian(coarse)
        p = jnp.array([eps, tau])
        off = jnp.zeros(7) if roff is None else jnp.asarray(roff, float)

        def rj(z):
            return rj_z(jnp.asarray(z), p, off)

        return newton_gd(rj, z0, residual=lambda z: res(jnp.asarray(z), p, off),
                         tol=tol or self.opts["tolerance"], max_iter=max_iter or self.opts["max_iterations"])

    def multistart(self, eps, count, seed, polish=8, progress=None, enough=3, max_iter=25):
        """Random costates (standard normal in canonical units) at ``eps``: all ``count`` flown at
        once (one ``vmap`` of the shot), the ``polish`` with the smallest residuals then solved by
        Newton one by one (a batched Newton would compile the Jacobian of a vmapped adaptive
        flight inside a loop: minutes, for seconds of work), at most ``max_iter`` iterations each
        and until ``enough`` have converged. Returns the converged results. (On the 2-revolution
        Earth -> Venus energy problem, eps = 1, the polished starts converged in 7 - 18 iterations,
        every one to the same extremal; a start that fails takes the whole budget.)"""
        rng = np.random.default_rng(seed)
        return self.screened(rng.standard_normal((count, 7)), eps, polish=polish, progress=progress, enough=enough,
                             max_iter=max_iter, label="multi-start")

    def screened(self, Z0, eps, *, polish=8, progress=None, enough=3, max_iter=25, label="start"):
        """The starts ``Z0`` (rows) flown at once at ``eps`` on the coarse flight; the ``polish``
        with the smallest finite residuals solved by Newton in turn until ``enough`` converge.
        Returns ``(converged results, the screen's residual norms)``."""
        Z0 = np.asarray(Z0, float)
        res, _ = self.functions(coarse=True)
        p, zero = jnp.array([eps, 1.0]), jnp.zeros(7)
        screen = jax.jit(jax.vmap(lambda z: res(z, p, zero)[0]))
        R = np.asarray(screen(jnp.asarray(Z0)))
        norms = np.where(np.all(np.isfinite(R), axis=1), np.max(np.abs(R), axis=1), np.inf)
        found = []
        for i in np.argsort(norms)[:polish]:
            if not np.isfinite(norms[i]):
                continue
            r = self.shoot(Z0[i], eps, tol=self.opts["continuation_corrector_tolerance"], coarse=True,
                           max_iter=max_iter)
            if progress:
                progress(f"  {label} {i}: {r.status}, |r| = {r.residual_norm:.1e} (from {norms[i]:.1e})")
            if r.converged:
                found.append(r)
                if len(found) >= enough:
                    break
        return found, norms

    def homotopy(self, z0, eps0, eps_end, progress=None):
        """Follow the smoothed extremal from ``eps0`` down to ``eps_end`` in ``ln eps``: a predictor
        along the path's tangent, ``dz/d ln eps = -J_z^-1 ∂r/∂ ln eps`` (the implicit-function
        theorem, from the Jacobian the corrector has anyway), then Newton at the new ``eps``; the step
        grows by 1.5 when the corrector needs at most 3 iterations, shrinks by 0.7 beyond 5, and is
        halved when it fails. Below ``HANDOVER_EPS`` a step that has fallen under ``STALL_FRACTION`` of
        the first ends the homotopy there: the bang-bang solve takes over (on GTO -> GEO over 55.6
        revolutions the path crawled at eps = 8.1e-4, steps of 1e-3 in ln eps, 10 s each). At the
        full integration tolerance: at small ``eps`` the throttle turns sharply and a coarse flight
        makes the residual noisy. Returns a `Homotopy`."""
        res, rjp = self.functions(coarse=False)
        zero = jnp.zeros(7)
        say = progress or (lambda *a: None)
        tol = self.opts["continuation_corrector_tolerance"]  # raised to the noise floor where one is met
        z, eps = np.asarray(z0, float), float(eps0)
        r, Jz, Jp, aux = rjp(jnp.asarray(z), jnp.array([eps, 1.0]), zero)
        h = -abs(self.opts["smoothing_step"]) * math.log(eps0 / eps_end)
        h_min, h_first = 1e-4 * abs(h), abs(h)
        out = Homotopy(z=z, eps=eps, aux=aux)
        while eps > eps_end * (1 + 1e-12):
            if eps <= HANDOVER_EPS and abs(h) < STALL_FRACTION * h_first:
                # the path turns back or crawls (GTO -> GEO over 55.6 revolutions: steps of 1e-3 in ln eps
                # near eps = 8.1e-4); the throttle is sharp enough here for the bang-bang solve
                out.message = (f"smoothing homotopy: the step fell to {abs(h):.1e} in ln eps at eps = {eps:.3e}, "
                               f"below {STALL_FRACTION:g} of the first; the bang-bang solve starts from here")
                out.handover = True
                break
            new = max(eps_end, eps * math.exp(h))
            tz = -np.linalg.lstsq(np.asarray(Jz), np.asarray(Jp)[:, 0], rcond=None)[0]  # dz/d eps
            guess = z + tz * (new - eps)
            t0 = time.perf_counter()
            rr = self.correct(guess, new, Jz, tol)
            dt = time.perf_counter() - t0
            at_floor = not rr.converged and rr.residual_norm <= NOISE_FLOOR_TOL and rr.status != "integration_failed"
            if at_floor:
                # the corrector got to the flight's noise floor and no lower: on the path to that
                # accuracy; later correctors stop there (else every step takes 8 iterations of noise
                # and the path crawls: GTO -> GEO, steps of 4e-3 in ln eps at eps = 7.4e-4)
                tol = min(NOISE_FLOOR_TOL, max(tol, 2.0 * rr.residual_norm))
                out.noise_floor = max(out.noise_floor, rr.residual_norm)
                say(f"  smoothing: the corrector stopped at |r| = {rr.residual_norm:.1e} (the flight's noise floor); "
                    f"the path's tolerance is now {tol:.1e}")
                rr = dataclasses.replace(rr, status="converged")
            if rr.converged:
                z, eps = np.asarray(rr.z), new
                t0 = time.perf_counter()
                r, Jz, Jp, aux = rjp(jnp.asarray(z), jnp.array([eps, 1.0]), zero)  # the next predictor's
                jax.block_until_ready(Jz)
                dp = time.perf_counter() - t0
                # a step's shooting: its corrector and the Jacobians of the next prediction
                out.path.append({"eps": new, "objective": float(rr.aux["objective"]), "corrector": rr.iterations,
                                 "seconds": dt, "predictor_seconds": dp,
                                 "seconds_per_iteration": (dt + dp) / max(rr.iterations, 1)})
                out.steps += 1
                if at_floor:  # its iterations went into the noise: they say nothing of the step
                    pass
                elif rr.iterations <= QUICK_CORRECTOR:
                    h *= 1.5
                elif rr.iterations > SLOW_CORRECTOR:
                    h *= 0.7
                say(f"  smoothing: eps = {eps:.3e}, |r| = {rr.residual_norm:.1e} in {rr.iterations} corrector "
                    f"iterations ({dt:.2f} s)")
            else:
                out.refused += 1
                h *= 0.5
            if abs(h) < h_min:  # refused steps, or accepted ones that each took many iterations
                out.message = (f"smoothing homotopy: the step fell below {h_min:.1e} in ln eps at eps = {eps:.3e} "
                               f"({rr.status} at {new:.3e})")
                break
        out.z, out.eps, out.aux = z, eps, aux
        out.reached = eps <= eps_end * (1 + 1e-12)
        if out.reached:
            out.message = f"smoothing homotopy: reached eps = {eps:.1e} in {out.steps} steps ({out.refused} refused)"
            if out.noise_floor:
                out.message += f", correctors accepted at the flight's noise floor up to |r| = {out.noise_floor:.1e}"
        return out

    def correct(self, guess, eps, Jz, tol) -> ShootingResult:
        """The homotopy's corrector at ``eps`` from the predicted ``guess``: Broyden from the
        previous point's Jacobian ``Jz`` (`shooting.broyden`, at most ``SECANT_ITERATIONS``), then,
        where it does not converge, Newton (at most 8 iterations) from its best point. The result's
        iterations and evaluations are both methods' (its ``solver`` says whether Newton ran)."""
        res = self.functions(coarse=False)[0]
        p, zero = jnp.array([eps, 1.0]), jnp.zeros(7)
        sec = broyden(lambda z: res(jnp.asarray(z), p, zero), guess, Jz, tol=tol, max_iter=SECANT_ITERATIONS)
        if sec.converged or sec.status == "integration_failed":
            return sec
        rr = self.shoot(sec.z, eps, tol=tol, max_iter=8)
        return dataclasses.replace(rr, iterations=rr.iterations + sec.iterations,
                                   evaluations=rr.evaluations + sec.evaluations, solver="broyden+newton_gd")

    # -- the switching structure and the exact bang-bang problem
    def sample(self, z, eps, n=4001, nodes=None):
        """Dense ``(t, x, lam, u, rho)`` along the smoothed extremal (canonical units), at ``n``
        uniform nodes or at the given sorted ``nodes`` (from ``s0``)."""
        bp = self.bp(eps)
        nodes = jnp.linspace(self.s0, self.end, n) if nodes is None else jnp.asarray(nodes, float)
        key = ("sample", float(eps))  # one program per smoothing: switch_structure samples it three times
        if key not in self._jit:
            self._jit[key] = jax.jit(bp.sample)
        out, status = self._jit[key](jnp.asarray(z), nodes)
        rho = jax.vmap(lambda s, x, lm: switching_function(self.steer, self.kappa)(s, x, lm, self.k))(
            nodes, out["x"], out["lam"])
        return {k: np.asarray(v) for k, v in out.items()} | {"rho": np.asarray(rho)}, int(status)

    def structure(self, t, rho):
        """``(switch times, throttle of the first arc)`` from the sign changes of ``rho`` on a dense
        grid (thrust where ``rho < 0``), each by linear interpolation between its two samples."""
        neg = rho < 0
        idx = np.flatnonzero(neg[1:] != neg[:-1])
        times = [float(t[i] - rho[i] * (t[i + 1] - t[i]) / (rho[i + 1] - rho[i])) for i in idx]
        return np.asarray(times), float(neg[0])

    def switch_structure(self, z, eps, n, rounds=2):
        """The structure of the smoothed extremal ``z`` at ``eps``: the sign changes of ``rho`` on
        ``n`` uniform samples, then each located again on a finer grid inside its bracket (the ``n``
        nodes shared among the brackets; ``rounds`` times). Why: the bang-bang solve is started at
        these times, and over many revolutions its residual is very sensitive to them (GTO -> GEO, 154
        switches, eps = 1e-6: |r| = 13 at times interpolated between samples 800 s apart)."""
        dense, _ = self.sample(z, eps, n=n)
        t, rho = dense["s"], dense["rho"]
        times, first = self.structure(t, rho)
        brackets = np.stack([t[:-1], t[1:]], axis=1)[np.flatnonzero((rho[1:] < 0) != (rho[:-1] < 0))]
        for _ in range(rounds if len(times) else 0):
            q = max(3, (n - 2) // len(times))
            fine = np.concatenate([np.linspace(a, b, q) for a, b in brackets])
            nodes = np.concatenate([[self.s0], fine, [self.end]])
            nodes = np.concatenate([nodes, np.full(max(0, n - nodes.size), self.end)])  # one shape: n nodes
            out, _ = self.sample(z, eps, nodes=nodes)
            rf = out["rho"][1:1 + fine.size].reshape(len(times), q)
            tf = fine.reshape(len(times), q)
            for j in range(len(times)):
                neg = rf[j] < 0
                k = np.flatnonzero(neg[1:] != neg[:-1])
                if k.size != 1:  # the crossing left its bracket or split (rho tangent to zero): keep the estimate
                    continue
                i = int(k[0])
                times[j] = tf[j, i] - rf[j, i] * (tf[j, i + 1] - tf[j, i]) / (rf[j, i + 1] - rf[j, i])
                brackets[j] = tf[j, i], tf[j, i + 1]
        return np.asarray(times), first


@dataclasses.dataclass(frozen=True, eq=False)
class BangBang:
    """The exact (``eps = 0``) minimum-fuel problem with a given switching structure: arcs of
    throttle 1 and 0 alternating from ``first``, switching at unknown times. Unknowns
    ``z = (lam(t0) (7), t_1, ..., t_K)``; residuals ``(terminal conditions and transversality of
    the flight arc by arc, rho(t_j) for each switch)``."""

    tr: FuelTransfer
    first: float
    count: int

    def residual_aux(self, z):
        tr = self.tr
        n = 7
        times = z[n:]
        lam = z[:n]
        bp_on = tr.bang_problem(1.0)
        rho = switching_function(tr.steer, tr.kappa)
        edges = jnp.concatenate([jnp.array([tr.s0]), times, jnp.array([tr.end])])
        arc_index = jnp.arange(self.count + 1)
        throttles = jnp.where((arc_index % 2 == 0) == (self.first > 0.5), 1.0, 0.0)

        def arc(carry, ab):
            # one arc of constant throttle; a scan over the arcs, so the program holds one flight
            # whatever the number of switches (unrolled, its compilation took ~20 s at 4 switches)
            y, status = carry
            a, b, throttle = ab
            bp = tr.bang_problem(throttle)
            y, st = bp.integrator(bp.flow(-1.0), y, a, b)
            return (y, jnp.maximum(status, st).astype(status.dtype)), rho(b, y[:n], y[n:2 * n], tr.k)

        (y, status), rhos = jax.lax.scan(arc, (bp_on.initial(lam), jnp.zeros((), jnp.int32)),
                                         (edges[:-1], edges[1:], throttles))
        rhos = rhos[:-1]  # at the switches (the last arc ends at the final time)
        # the generic end conditions (terminal + transversality), from the final point
        r_end, aux = _end_residual(bp_on, y)
        r = jnp.concatenate([r_end, rhos])
        r = jnp.where(status == 0, r, jnp.nan)
        return r, {**aux, "status": status, "zf": y}

    def residual_and_jacobian(self):
        """A jitted ``z -> (r, J, aux)`` whose ``J`` is assembled from each arc's transition matrix
        ``M_j = ∂y(end)/∂y(start)`` (``y = (x, lam, J)``, 15 components: 5 forward passes of 3
        tangents over the flight, whatever the number of switches) by the chain rule:

            P_0 = ∂y(s0)/∂z,   P_{j+1} = M_j P_j - M_j F_j(y(t_j)) e_{t_j}^T + F_j(y(t_{j+1})) e_{t_{j+1}}^T

        (``F_j`` the flow of arc ``j``, ``e_t`` the unknown switch time's column; a fixed end has
        none), the switch rows ``∇rho · P_j + ∂rho/∂s e_{t_j}`` and the end rows ``∂r_end/∂y · P``.
        The derivative in a switch time is the flow's (``M (F_before - F_after)`` in effect), not
        the discretised integrator's: the same to the integration tolerance. Differentiating the
        whole flight in ``z`` instead pushes ``7 + K`` tangents through it: GTO -> GEO has K = 154,
        54 passes."""
        tr = self.tr
        n, K = 7, self.count
        N = 2 * n + 1
        bp_on = tr.bang_problem(1.0)
        rho = switching_function(tr.steer, tr.kappa)

        def rho_y(s, y):
            return rho(s, y[:n], y[n:2 * n], tr.k)

        drho = jax.grad(rho_y, argnums=(0, 1))

        def arc_map(y, a, b, throttle):
            bp = tr.bang_problem(throttle)
            y1, st = bp.integrator(bp.flow(-1.0), y, a, b)
            return y1, (y1, st)

        transition = jacfwd_chunked(arc_map, chunk=CHUNK, has_aux=True)

        def end_res(y):
            return _end_residual(bp_on, y)

        @jax.jit
        def rj(z):
            lam, times = z[:n], z[n:]
            edges = jnp.concatenate([jnp.array([tr.s0]), times, jnp.array([tr.end])])
            idx = jnp.arange(K + 1)
            throttles = jnp.where((idx % 2 == 0) == (self.first > 0.5), 1.0, 0.0)
            P0 = jnp.zeros((N, n + K)).at[n:2 * n, :n].set(jnp.eye(n))

            def arc(carry, inp):
                y, P, status = carry
                j, a, b, throttle = inp
                M, (y1, st) = transition(y, a, b, throttle)
                F = tr.bang_problem(throttle).flow(-1.0)
                e_start = jax.nn.one_hot(j - 1, K) * (j >= 1)  # a switch time's column (none at s0, tf)
                e_end = jax.nn.one_hot(j, K) * (j < K)
                P = M @ P
                P = P.at[:, n:].add(jnp.outer(-M @ F(a, y), e_start) + jnp.outer(F(b, y1), e_end))
                ds, dy = drho(b, y1)
                row = dy @ P + ds * jnp.concatenate([jnp.zeros(n), e_end])
                return (y1, P, jnp.maximum(status, st).astype(status.dtype)), (rho_y(b, y1), row)

            (y, P, status), (rhos, rows) = jax.lax.scan(
                arc, (bp_on.initial(lam), P0, jnp.zeros((), jnp.int32)), (idx, edges[:-1], edges[1:], throttles))
            (r_end, aux), (J_end, _) = end_res(y), jax.jacfwd(end_res, has_aux=True)(y)
            r = jnp.concatenate([r_end, rhos[:-1]])
            J = jnp.concatenate([J_end @ P, rows[:-1]])
            r = jnp.where(status == 0, r, jnp.nan)
            return r, J, {**aux, "status": status, "zf": y}

        return rj


def _end_residual(bp: BoundaryProblem, zf):
    """Terminal conditions and projected transversality at the final point ``zf`` (as
    `BoundaryProblem.residual_aux` does; fixed end, ``lam0 = -1``)."""
    n = bp.n
    xf, lamf = zf[:n], zf[n:2 * n]
    g = bp.terminal(bp.end, xf)
    G = jax.jacfwd(bp.terminal, argnums=1)(bp.end, xf)
    from .pmp import _null_basis

    N = _null_basis(G, n)
    nu = jnp.linalg.solve(G @ G.T, G @ lamf)
    return jnp.concatenate([g, N.T @ (lamf - G.T @ nu)]), {"objective": zf[2 * n]}


@dataclasses.dataclass
class _Run:
    """One solve's context for the chain's strategies (`chain.run_chain`): the problem, its options
    and scaled BVPs, the progress callback, the clock and the stages' times (the solution's
    ``extra.timing``)."""

    problem: Problem
    tr: FuelTransfer
    opts: dict
    say: object
    t0: float
    timing: dict = dataclasses.field(default_factory=dict)
    label: str = "indirect/fuel"
    no_start: str = ("no extremal of the smoothed problem found at the start: more multi-start points "
                     "([solver.indirect] multistart), another seed, or --init with a direct solution")

    def failure(self, message):
        return _failure(self.problem, self.tr, message, self.t0)


@dataclasses.dataclass
class _Extremal:
    """A start's result: the converged shot and the smoothing it is an extremal of."""

    shot: ShootingResult
    eps: float


@dataclasses.dataclass(frozen=True)
class InitCostates:
    """Start 1 (module docstring): the costates of ``init`` (a direct solution's estimate), shot at
    the first smoothing of 1e-3, 1e-2, 1e-1, ``smoothing_start`` that converges, each attempt from
    the best point of the ones before, on the coarse flight and finished on the full one below
    ``FLOOR_POLISH``; where none converges, the rescaled estimates (`rescaled_estimates`, at
    ``RESCALE_SMOOTHINGS``). Nothing when ``init`` carries no costate estimate."""

    init: Solution | None
    name: str = "init costates"

    def run(self, ctx: _Run) -> _Extremal | None:
        if self.init is None or "costate_estimate" not in self.init.extra:
            return None
        tr, opts, say = ctx.tr, ctx.opts, ctx.say
        eps0 = opts["smoothing_start"]
        z = estimate = costates_from_estimate(tr, self.init.extra["costate_estimate"])
        best = np.inf
        # the direct solution is (nearly) bang-bang: its costates are nearest the small smoothings
        for eps in sorted({min(eps0, e) for e in (1e-3, 1e-2, 1e-1, eps0)}):
            r = tr.shoot(z, eps, tol=opts["continuation_corrector_tolerance"], coarse=True)
            say(f"indirect/fuel: from the init's costates at eps = {eps:g}: {r.status}, |r| = {r.residual_norm:.1e}")
            if not r.converged and r.residual_norm < FLOOR_POLISH:
                # the coarse flight's own noise floor: over many revolutions (GTO -> GEO, 55.6 revolutions) its
                # 1e-9 tolerance leaves |r| ~ 1e-7 > the corrector's 1e-8; finish at full tolerance
                r = tr.shoot(r.z, eps, tol=opts["continuation_corrector_tolerance"], max_iter=10)
                say(f"indirect/fuel:   at the full integration tolerance: {r.status}, |r| = {r.residual_norm:.1e}")
            if r.converged:
                return _Extremal(r, eps)
            if r.residual_norm < best:  # the next smoothing starts from the best point found so far
                best, z = r.residual_norm, np.asarray(r.z)
        return self.rescaled(ctx, estimate)

    @staticmethod
    def rescaled(ctx: _Run, z) -> _Extremal | None:
        """The estimate's costates rescaled (`rescaled_estimates`), screened and polished at
        ``RESCALE_SMOOTHINGS`` in turn; the least costly extremal found."""
        tr, opts, say = ctx.tr, ctx.opts, ctx.say
        Z = rescaled_estimates(z)
        for eps in sorted({min(opts["smoothing_start"], e) for e in RESCALE_SMOOTHINGS}):
            found, norms = tr.screened(Z, eps, polish=RESCALE_POLISH, enough=2, max_iter=30, label="rescaled")
            say(f"indirect/fuel: the init's costates rescaled ({len(Z)} levels of the switching function) at "
                f"eps = {eps:g}: {len(found)} extremals ({int(np.isfinite(norms).sum())} flights reach the end)")
            if found:
                return _Extremal(min(found, key=lambda f: float(f.aux["objective"])), eps)
        return None


@dataclasses.dataclass(frozen=True)
class TargetContinuation:
    """Start 0 (module docstring): ``init`` an exact extremal of this flight (the same departure,
    time and mass) to other target values, such as the answer without an arrival bound
    (`lowthrust.pipeline.window.solve_arrival_bound`): its costates shot with the end it reached as
    the targets (the residual offset by what it misses of the file's), then continued to the file's targets
    (`FuelTransfer.target_continuation`), at the smoothings ``TARGET_SMOOTHINGS`` in turn (each
    from the best point of the ones before) until one reaches them. Nothing when ``init`` carries
    no exact costates or starts elsewhere."""

    init: Solution | None
    name: str = "target continuation"

    def run(self, ctx: _Run) -> _Extremal | None:
        tr, opts, say = ctx.tr, ctx.opts, ctx.say
        z = exact_costates(tr, self.init)
        if z is None:
            return None
        xf = jnp.asarray(np.asarray(self.init.final_state, float))
        g = np.asarray(target_residuals(ctx.problem, xf, tr.k), float)
        roff = np.concatenate([g, np.zeros(7 - g.size)])
        say(f"indirect/fuel: from the exact extremal of the init, which misses this problem's targets by "
            f"{np.max(np.abs(g)):.1e}: continued to them")
        best = np.inf
        # the continuation is easier the smoother the problem (Earth -> Mars to the 1 km/s bound: 62
        # steps at 1e-2; at 1e-3 the step budget was spent at tau = 0.94): 1e-2 first, the exact
        # extremal's own smoothing 1e-3 last
        for eps in dict.fromkeys(min(opts["smoothing_start"], e) for e in TARGET_SMOOTHINGS):
            r = tr.shoot(z, eps, tol=opts["continuation_corrector_tolerance"], coarse=True, tau=0.0, roff=roff,
                         max_iter=EXACT_START_ITERATIONS)
            say(f"indirect/fuel:   the init's costates to its own end at eps = {eps:g}: {r.status}, "
                f"|r| = {r.residual_norm:.1e}")
            if r.converged:
                path, shot = tr.target_continuation(r.z, eps, roff, progress=say)
                say(f"indirect/fuel:   continued to the file's targets at eps = {eps:g}: {path.message} "
                    f"({path.steps} steps, {path.rejected} refused)"
                    + (f"; {shot.status}, |r| = {shot.residual_norm:.1e}" if shot is not None else ""))
                if shot is not None and shot.converged:
                    return _Extremal(shot, eps)
            if r.residual_norm < best:
                best, z = r.residual_norm, np.asarray(r.z)
        return None


def exact_start_for(sol: Solution | None, problem: Problem) -> bool:
    """Whether ``sol`` is an exact minimum-fuel answer (its ``costates0``, `_solution`) of the same
    flight as ``problem``: the same initial state, start and end (its targets may differ)."""
    if sol is None or sol.method != "indirect" or sol.extra.get("costates_units") != EXACT_UNITS or \
            "canonical_units" not in sol.extra:
        return False
    return bool(np.allclose(np.asarray(sol.initial_state, float), np.asarray(problem.x0, float), rtol=1e-12, atol=0.0)
                and math.isclose(float(sol.independent["end"]), float(problem.final.value), rel_tol=1e-12)
                and math.isclose(float(sol.independent["start"]), float(problem.s0), rel_tol=0.0, abs_tol=1e-9))


def exact_costates(tr: FuelTransfer, sol: Solution | None) -> np.ndarray | None:
    """Canonical ``lam(t0)`` of this transfer from an indirect fuel solution of the same flight (its
    ``costates0`` in its own canonical units, the running form: `_solution`), or None when ``sol``
    carries none or starts from another state or flies another time."""
    if not exact_start_for(sol, tr.problem):
        return None
    u = sol.extra["canonical_units"]
    lam_si = np.asarray(sol.extra["costates0"], float) * np.array([u["Mu"] / u["Lu"], *[u["Mu"]] * 5, 1.0])
    return lam_si * tr.D / tr.Mu


@dataclasses.dataclass(frozen=True)
class MultiStart:
    """Start 2 (module docstring): `FuelTransfer.multistart` at ``smoothing_start``; the extremal of
    least cost of the ones it finds."""

    name: str = "multi-start"

    def run(self, ctx: _Run) -> _Extremal | None:
        tr, opts, say = ctx.tr, ctx.opts, ctx.say
        eps0 = opts["smoothing_start"]
        found, _ = tr.multistart(eps0, opts["multistart"], opts["seed"], progress=say)
        say(f"indirect/fuel: multi-start at eps = {eps0:g}: {len(found)} extremals from the best of "
            f"{opts['multistart']} random starts")
        return _Extremal(min(found, key=lambda f: float(f.aux["objective"])), eps0) if found else None


@dataclasses.dataclass(frozen=True)
class TimeOfFlightStart:
    """Start 3 (module docstring): where the multi-start finds nothing, the multi-start of the
    problem with ``time_of_flight_start`` times the time of flight (more time: an easier
    rendezvous), the smoothing homotopy there down to ``TOF_SMOOTHING``, and the continuation of
    that extremal back to the file's time of flight (`FuelTransfer.time_of_flight_continuation`),
    where the homotopy goes on. Why at a small smoothing: the heavily smoothed problem keeps the
    throttle off full thrust, so it is the one that becomes hard as the time shrinks (3-revolution
    Earth -> Venus: 16 starts at eps = 1 find nothing at 0.9 or 1 times the time of flight, nor at
    1.5 or 2 times the thrust, and find an extremal at 1.1 and 1.25 times the time of flight, whose
    continuation back at eps = 1 stops at a fold at tau = 0.49)."""

    name: str = "time-of-flight continuation"

    def run(self, ctx: _Run) -> _Extremal | None:
        tr, opts, say, problem = ctx.tr, ctx.opts, ctx.say, ctx.problem
        factor, eps0 = opts["time_of_flight_start"], opts["smoothing_start"]
        if factor <= 1.0 or opts["multistart"] <= 0:
            return None
        longer = dataclasses.replace(problem, final=dataclasses.replace(problem.final,
                                                                        value=problem.final.value * factor))
        longer_tr = FuelTransfer(longer, opts)
        found, _ = longer_tr.multistart(eps0, opts["multistart"], opts["seed"], progress=say)
        say(f"indirect/fuel: multi-start at {factor:g} times the time of flight: {len(found)} extremals")
        if not found:
            return None
        best = min(found, key=lambda f: float(f.aux["objective"]))
        eps = min(eps0, TOF_SMOOTHING)
        if eps < eps0:
            hom = longer_tr.homotopy(np.asarray(best.z), eps0, eps, progress=say)
            say(f"indirect/fuel: at {factor:g} times the time of flight: {hom.message}")
            if not hom.reached:
                return None
            z1 = hom.z
        else:
            z1 = np.asarray(best.z)
        cont = tr.time_of_flight_continuation(z1, factor, eps, progress=say)
        say(f"indirect/fuel: time of flight x{factor:g} -> x1 at eps = {eps:g}: {cont.message} ({cont.steps} "
            f"steps, {cont.rejected} refused)")
        if not cont.reached:
            return None
        shot = tr.shoot(cont.z, eps, tol=opts["continuation_corrector_tolerance"], max_iter=10)
        return _Extremal(shot, eps) if shot.converged else None


@dataclasses.dataclass(frozen=True)
class SmoothingPath:
    """The path (module docstring, 2): `FuelTransfer.homotopy` from the start's smoothing down to
    ``smoothing_end``; the bang-bang solve takes over from any end at most ``HANDOVER_EPS``."""

    name: str = "homotopy"

    def run(self, ctx: _Run, start: _Extremal) -> PathEnd:
        hom = ctx.tr.homotopy(np.asarray(start.shot.z), start.eps, ctx.opts["smoothing_end"], progress=ctx.say)
        if hom.eps > HANDOVER_EPS:
            return PathEnd(hom, False, hom.message,
                           f"the smoothing homotopy did not get below eps = {HANDOVER_EPS:g}: {hom.message}")
        return PathEnd(hom, True, hom.message)


@dataclasses.dataclass(frozen=True)
class BangBangFinish:
    """The finish (module docstring, 3): the last smoothed extremal at the full tolerance, its
    switching structure, the exact problem solved by `BangBang`'s Newton (with patience; stalled
    at the flight's noise floor is accepted) and the `Solution` (`_solution`)."""

    def run(self, ctx: _Run, hom: Homotopy) -> Solution:
        tr, opts, say, timing = ctx.tr, ctx.opts, ctx.say, ctx.timing
        # the last smoothed extremal at the full tolerance, a few iterations at most: it only gives the
        # structure and the bang-bang solve's start (at eps = 1e-6 its residual's floor is about 1e-10,
        # where 60 iterations at 1e-12 took 8 s and changed nothing)
        smooth = tr.shoot(hom.z, hom.eps, max_iter=4)
        say(f"indirect/fuel: eps = {hom.eps:.3g}: {smooth.status}, |r| = {smooth.residual_norm:.1e}, propellant "
            f"{float(smooth.aux['objective']) * tr.Mu:.9g} kg")
        t = time.perf_counter()
        times, first = tr.switch_structure(smooth.z, hom.eps, opts["structure_samples"])
        bb = BangBang(tr, first, len(times))
        # the line searches' trial points need the residual alone (one flight, not a Jacobian's passes)
        exact = newton_gd(bb.residual_and_jacobian(), np.concatenate([np.asarray(smooth.z), times]),
                          residual=jax.jit(bb.residual_aux), tol=opts["tolerance"], max_iter=opts["max_iterations"],
                          progress=say if len(times) > LONG_BANG_BANG else None, patience=BANG_BANG_PATIENCE)
        if exact.status == "stalled" and exact.residual_norm <= NOISE_FLOOR_TOL:
            # Newton and gradient descent can lower |r| no further: the flight's own noise floor (over
            # 55.6 revolutions, GTO -> GEO, 1e-8 - 2e-7 at rtol 1e-12), not a wrong structure
            exact = dataclasses.replace(exact, status="converged", message=(
                f"|r| = {exact.residual_norm:.1e}: the flight's noise floor (stalled there; tolerance "
                f"{opts['tolerance']:g} not reachable over this flight, accepted below {NOISE_FLOOR_TOL:g})"))
        timing["bang_bang"] = time.perf_counter() - t
        say(f"indirect/fuel: bang-bang solve with {len(times)} switches: {exact.status}, "
            f"|r| = {exact.residual_norm:.1e}")
        return _solution(ctx.problem, tr, bb, exact, smooth, hom, timing, ctx.t0, say)


def solve(problem: Problem, *, init=None, progress=print, **overrides) -> Solution:
    """Minimum fuel on ``mee`` at a fixed time by the chain of the module docstring: the starts
    `InitCostates` then `MultiStart`, the path `SmoothingPath`, the finish `BangBangFinish`, run by
    `chain.run_chain`."""
    t0 = time.perf_counter()
    say = progress or (lambda *a: None)
    opts = read_options(problem, overrides)
    tr = FuelTransfer(problem, opts)
    eps0, eps_end = opts["smoothing_start"], opts["smoothing_end"]
    say(f"indirect/fuel: canonical units Lu = {tr.Lu:.6g} m, Tu = {tr.Tu:.6g} s, Mu = {tr.Mu:g} kg; "
        f"smoothing {eps0:g} -> {eps_end:g}")
    ctx = _Run(problem, tr, opts, say, t0)
    return run_chain([TargetContinuation(init), InitCostates(init), MultiStart(), TimeOfFlightStart()],
                     [SmoothingPath()], BangBangFinish(),
                     ctx, say)


def rescaled_estimates(z) -> np.ndarray:
    """Starts around an estimate ``z = (lam_el (6), lam_m)`` (canonical): ``(c lam_el, c lam_m +
    d)`` for ``c`` in ``RESCALE_FACTORS`` and ``d`` in ``RESCALE_SHIFTS``, the estimate itself
    first. Why these two: the switching function ``rho = 1 - (|a| + beta) / kappa`` has ``|a|``
    proportional to ``lam_el`` and ``beta`` to ``lam_m``, so ``c`` and ``d`` move its level, which
    decides where the engine burns; a direct solution's discrete adjoint gets its shape right
    and its level wrong where the direct optimum is off bang-bang (measured: Earth -> Mars leaving
    2033-03-01, 500 d at 1 N, the MLM's 67 segments with partial throttles on 18: ``rho`` below 0
    at every node, coasts included; every flight from it burnt the whole mass; at ``c = 0.35``,
    ``d = -0.25`` Newton converged at eps = 0.01, the homotopy reached eps = 1e-6 and the bang-bang
    solve the 5-switch extremal, 177.169 kg against the MLM's 177.321 kg)."""
    z = np.asarray(z, float)
    out = [z] + [np.concatenate([c * z[:MASS], [c * z[MASS] + d]]) for c in RESCALE_FACTORS for d in RESCALE_SHIFTS]
    return np.array(out)


def costates_from_estimate(tr: FuelTransfer, estimate: dict) -> np.ndarray:
    """Canonical ``lam(t0)`` from a costate estimate at the start (SI, ``lam0 = -1`` on the file's
    objective in kg, the fuel as the terminal ``m(t0) - m(tf)``): ``lam_c = lam D / Mu`` (the cost
    is scaled by ``Mu``), and the mass costate shifted by -1: with the fuel as the running cost
    ``-dm/dt`` here, ``H = lam_el·f_el + (lam_m + 1) dm/dt`` must equal the terminal form's, whose
    ``lam_m(tf) = 1`` where this one's is 0."""
    lam = np.asarray(estimate["values"][0], float) * tr.D / tr.Mu
    lam[6] -= 1.0
    return lam


def _failure(problem, tr, message, t0):
    from ..solvers import fly_problem

    sol = fly_problem(problem, verify=False)  # the caller re-flies what it keeps (the CLI does; a chain may drop it)
    return sol.with_(status=Status.NOT_CONVERGED, method="indirect", message=message,
                     wall_time=time.perf_counter() - t0)


def _solution(problem, tr: FuelTransfer, bb: BangBang, exact: ShootingResult, smooth, hom, timing, t0, say):
    """The Solution of the bang-bang extremal: control samples with a repeated node at every switch
    (a jump), the arcs, the switching function along the flight."""
    n = 7
    z = np.asarray(exact.z)
    times = z[n:]
    # switch times that cross by a rounding error (two switches at one time: an arc of zero length)
    # would make the written nodes run backwards: held monotone, inside the time of flight
    edges = np.clip(np.maximum.accumulate(np.concatenate([[tr.s0], times, [tr.end]])), tr.s0, tr.end)
    rho_fn = switching_function(tr.steer, tr.kappa)
    S, D = tr.S, tr.D
    t_dense = time.perf_counter()
    counts = [max(16, int(tr.opts["structure_samples"] * (edges[j + 1] - edges[j]) / (tr.end - tr.s0)) + 16)
              for j in range(len(edges) - 1)]
    y0 = tr.bang_problem(1.0).initial(jnp.asarray(z[:n]))
    grids = [np.linspace(float(edges[j]), float(edges[j + 1]), m) for j, m in enumerate(counts)]
    out = _sample_arcs(tr, rho_fn, bb.first, y0, grids)
    # the control is re-flown from these samples (cubic within an arc): over many revolutions samples
    # uniform in time are too sparse where the orbit is fast. GTO -> GEO (55.6 revolutions, 6402
    # samples): the shared verifier's re-flight missed the target by 1.1e-5. Where an arc turns through
    # more than its samples allow, it is sampled again uniformly in true longitude.
    il = list(problem.model.state_names).index("l")
    turns = [abs(float(ys[-1, il] - ys[0, il])) for ys in out[1]]
    wanted = [max(m, int(math.ceil(SAMPLES_PER_RADIAN * dl)) + 16) for m, dl in zip(counts, turns)]
    if wanted != counts:
        grids = []
        for (t_arc, ys), m in zip(zip(out[0], out[1]), wanted):
            l_arc = ys[:, il]
            grid = np.interp(np.linspace(l_arc[0], l_arc[-1], m), l_arc, t_arc) if l_arc[-1] > l_arc[0] else \
                np.linspace(t_arc[0], t_arc[-1], m)
            grid[0], grid[-1] = t_arc[0], t_arc[-1]
            grids.append(grid)
        out = _sample_arcs(tr, rho_fn, bb.first, y0, grids)
    nodes_all, ys_all, us, rhos = out
    xs = [ys[:, :n] * D for ys in ys_all]
    lams = [ys[:, n:2 * n] for ys in ys_all]
    arcs = [{"kind": "burn" if (bb.first > 0.5) == (j % 2 == 0) else "coast", "start": float(edges[j]) * S,
             "end": float(edges[j + 1]) * S} for j in range(len(edges) - 1)]
    timing["dense_output"] = time.perf_counter() - t_dense
    t_all = np.concatenate(nodes_all) * S
    U = np.concatenate(us)
    X = np.concatenate(xs)
    R = np.concatenate(rhos)
    xf = X[-1]
    res = np.asarray(target_residuals(problem, jnp.asarray(xf), tr.k))
    # consistency of the structure: rho < 0 on burns, > 0 on coasts (within its tolerance)
    wrong = 0
    for arc, rh in zip(arcs, rhos):
        inner = rh[2:-2]
        wrong += int(np.sum(inner > 1e-9) if arc["kind"] == "burn" else np.sum(inner < -1e-9))
    # the smoothing is done here: `solve` comes this far only with the path at its end or handed over
    status = Status.CONVERGED if exact.converged and wrong == 0 else Status.NOT_CONVERGED
    propellant = float(problem.x0[6] - xf[6])
    shadow = _shadow_on_arcs(problem, tr, arcs, nodes_all, xs)
    message = (f"bang-bang extremal: {len(times)} switches, {sum(a['kind'] == 'burn' for a in arcs)} burn arcs; "
               f"shooting |r| = {exact.residual_norm:.1e}; {hom.message}")
    if shadow:
        pen = shadow["burn_penumbra_mean_nu"]
        message += (f"; the burns cross the umbra for {shadow['burn_umbra_s'] / 3600:.4g} h (no thrust, no flow: "
                    f"coasts) and the penumbra for {shadow['burn_penumbra_s'] / 3600:.4g} h"
                    + (f" (thrust at nu, mean {pen:.3g})" if pen is not None else ""))
    if wrong:
        message += f"; the switching function has the wrong sign at {wrong} samples inside arcs (structure incomplete)"
    targets, derived = targets_of(problem)
    sol = Solution(
        model=problem.model.name, constants=dict(problem.constants),
        independent={"name": "t", "start": float(problem.s0), "end": float(problem.final.value)},
        state_names=list(problem.model.state_names), control_names=list(problem.model.control_names),
        initial_state=np.asarray(problem.x0).tolist(), final_state=xf.tolist(),
        control={"kind": "samples", "interpolation": "cubic", "nodes": t_all.tolist(), "values": U.tolist()},
        objective={"name": "fuel", "value": propellant}, targets=targets, derived_targets=derived,
        status=status, message=message, method="indirect", problem=problem_record(problem),
        iterations=int(exact.iterations), wall_time=time.perf_counter() - t0,
        free_parameters=free_parameters(problem, float(problem.final.value), xf),
        residuals=dict(zip([c.quantity for c in problem.conditions], np.abs(res).tolist())),
        trajectory={"s": t_all.tolist(), "states": X.tolist(), "switching_function": R.tolist(),
                    "costates": np.concatenate(lams).tolist()},
        extra={"structure": {"arcs": arcs, "switches": len(times), "switch_times": (times * S).tolist(),
                             "first_arc": "burn" if bb.first > 0.5 else "coast",
                             **({"shadow": shadow} if shadow else {})},
               "smoothing": {"barrier": tr.barrier, "eps_reached": hom.eps, "steps": hom.steps,
                             "refused": hom.refused, "path": hom.path,
                             "propellant_at_eps_end": float(smooth.aux["objective"]) * tr.Mu},
               "costates0": z[:n].tolist(), "costates_units": EXACT_UNITS,
               "canonical_units": {"Lu": tr.Lu, "Tu": tr.Tu, "Mu": tr.Mu},
               "shooting_residual_norm": float(exact.residual_norm), "timing": timing},
        warnings=list(problem.warnings),
    )
    say(f"indirect/fuel: propellant {propellant:.9g} kg ({len(times)} switches), {sol.wall_time:.1f} s")
    t_verify = time.perf_counter()
    verification = verify_solution(sol)
    timing["verification"] = time.perf_counter() - t_verify  # the same dict as the solution's extra.timing
    missed = verification.get("max_target_residual")
    if missed is not None and missed > NOISE_FLOOR_TOL:  # the extremal is fine, its written samples are not
        sol = sol.with_(warnings=[*sol.warnings, f"the control's samples re-flown miss the target by {missed:.1e} "
                                  f"(above {NOISE_FLOOR_TOL:g}): too few samples per arc for this flight"])
    return sol.with_(verification=verification)


def _shadow_on_arcs(problem, tr: FuelTransfer, arcs, nodes_all, xs) -> dict:
    """Under a shadow, where the arcs meet it: each arc gets ``umbra_s`` and ``penumbra_s`` (and a
    burn its mean ``nu`` in the penumbra), from the fraction of the Sun seen at its written nodes
    (trapezoids); the totals over the burns. {} without a shadow."""
    forces = getattr(problem.model, "forces", None)
    if forces is None or forces.shadow is None:
        return {}
    nu_at = jax.jit(jax.vmap(lambda t, x: forces.illumination(t, x[:5], x[5], tr.k)))
    tot = {"burn_umbra_s": 0.0, "burn_penumbra_s": 0.0, "burn_penumbra_nu_s": 0.0}
    for arc, nodes, x in zip(arcs, nodes_all, xs):
        t = np.asarray(nodes, float) * tr.S
        nu = np.asarray(nu_at(jnp.asarray(t), jnp.asarray(x)))

        def mid(w, t=t):
            return float(np.sum(0.5 * (w[1:] + w[:-1]) * np.diff(t)))

        umbra, pen = (nu <= 0.0).astype(float), ((nu > 0.0) & (nu < 1.0)).astype(float)
        arc["umbra_s"], arc["penumbra_s"] = mid(umbra), mid(pen)
        if arc["kind"] == "burn":
            tot["burn_umbra_s"] += arc["umbra_s"]
            tot["burn_penumbra_s"] += arc["penumbra_s"]
            tot["burn_penumbra_nu_s"] += mid(pen * nu)
            if arc["penumbra_s"] > 0:
                arc["penumbra_mean_nu"] = mid(pen * nu) / arc["penumbra_s"]
    nu_s = tot.pop("burn_penumbra_nu_s")
    tot["burn_penumbra_mean_nu"] = nu_s / tot["burn_penumbra_s"] if tot["burn_penumbra_s"] > 0 else None
    tot["model"] = forces.shadow.kind
    return tot


def _sample_arcs(tr: FuelTransfer, rho_fn, first, y0, grids):
    """Fly the bang-bang extremal arc by arc from ``y0`` through each arc's node ``grids`` (canonical
    time, from its start to its end): ``(nodes, states+costates, controls, switching function)``,
    lists with one array per arc."""
    width = max(g.size for g in grids)
    sample_arc = _arc_sampler(tr, rho_fn, width)
    y = y0
    nodes_all, ys_all, us, rhos = [], [], [], []
    for j, nodes in enumerate(grids):
        on = (first > 0.5) == (j % 2 == 0)
        padded = np.concatenate([nodes, np.full(width - nodes.size, nodes[-1])])  # zero-length tails: one shape
        ys, u, rh = (np.asarray(a)[:nodes.size] for a in sample_arc(jnp.asarray(y), jnp.asarray(padded), float(on)))
        y = jnp.asarray(ys[-1])
        nodes_all.append(nodes)
        ys_all.append(ys)
        us.append(u)
        rhos.append(rh)
    return nodes_all, ys_all, us, rhos


def _arc_sampler(tr: FuelTransfer, rho_fn, count):
    """``(y0, nodes, throttle) -> (states+costates, control, switching function)`` at ``count``
    nodes of one arc of constant throttle: one compiled program for every arc (the throttle is an
    argument and shorter arcs repeat their last node: zero-length intervals cost nothing), instead
    of a compilation of the adaptive flow per arc."""
    n = 7

    @jax.jit
    def run(y0, nodes, throttle):
        bp = tr.bang_problem(throttle)
        ys, _ = bp.integrator.nodes(bp.flow(-1.0), y0, nodes)
        x, lam = ys[:, :n], ys[:, n:2 * n]
        u = jax.vmap(lambda s, xx, lm: bp.control_law(s, xx, lm, tr.k))(nodes, x, lam)
        rh = jax.vmap(lambda s, xx, lm: rho_fn(s, xx, lm, tr.k))(nodes, x, lam)
        return ys, u, rh

    return run


def supports(problem: Problem) -> bool:
    return problem.model.name == "mee" and problem.objective.name == "fuel" and not problem.final.free


__all__ = ["BangBang", "FuelTransfer", "smoothed_law", "solve", "supports", "switching_function"]
