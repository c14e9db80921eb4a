r"""Minimum-time MEE transfers (paper 001 problem 3) by the maximum principle, both forms.

Variables. The models are in SI; the shooting runs in canonical units: length ``Lu`` = the target
``p`` (else the initial one), time ``Tu = sqrt(Lu^3 / mu)``, through `pmp.scaled_model` (the
equations stay the model's own). For ``mee_longitude`` (``l`` independent) the state scale is
``(Lu, 1, 1, 1, 1, Tu)``; for ``mee_time`` it is ``(Lu, 1, 1, 1, 1, 1)`` with ``t = Tu s``.

Objective ``phi = t_f / Tu`` (``x_t(l_f)`` in the longitude form, ``s_f`` in the time form),
``L = 0``, normalised costates (``lam0`` an unknown, ``|lam(s0)| = 1``; a normal extremal has
``lam0 < 0``). Targets ``p, ex, ey, ix, iy`` (from the file) leave ``l`` (time form) or ``t``
(longitude form) free: transversality gives ``lam_l(t_f) = 0``, resp. ``lam_t(l_f) = lam0``.
The free end gives ``H(t_f) = -lam0``, resp. ``H(l_f) = 0`` (all by the generic mechanism).

Control law (`direction_law`): the thrust direction ``d`` (unit vector in the tau, r, n frame;
``theta = atan2(d_r, d_tau)``, ``psi = asin(d_n)``) maximising H. In the time form ``f`` is affine
in ``d`` and ``d`` is the primer vector ``B^T lam / |B^T lam|``. In the longitude form every rate
is divided by ``dl/dt``, also affine in ``d``, so ``H = (a·d + b)/(c·d + e)`` with ``e > |c|``; its
maximum ``h`` over ``|d| = 1`` solves ``|a - h c| = h e - b``, i.e. the larger root of
``(e^2 - |c|^2) h^2 - 2 (e b - a·c) h + b^2 - |a|^2 = 0``, and ``d = (a - h c)/|a - h c|`` (the
primer vector of the time form with ``lam_l = -h``). The coefficients ``a, b, c, e`` are read off
the model's own rhs at the four directions ``±tau, r, n`` — no equation is retyped.

The chain run by `solve` (every option in ``[solver.indirect]``, see `lowthrust.problem.options.INDIRECT_FAMILY`):

1. cold start where the transfer is short (the file's end guess is at most
   ``cold_start_max_revolutions``), else at an easy thrust (the acceleration
   ``continuation_start_acceleration``, 0.04 m/s^2 = 60 N on 1500 kg): a Newton homotopy
   ``r(z) - (1 - tau) r(z0)`` from flown extremals ``z0`` with signed random costates
   (`MeeTransfer.signed_starts`, ``multistart`` of them, ``seed``), continued in ``tau`` to 1;
2. continuation in thrust down to the file's thrust with the final longitude *fixed* along the way,
   ``l_f - l0`` proportional to ``thrust^-continuation_end_exponent`` (pseudo-arclength in log
   thrust; a fold stops it and is reported, never crossed into another family; one retry with a
   larger exponent);
3. global search over revolution counts at the file's thrust: the fixed-``l_f`` minimum-time
   family traced over ``l_f`` (``search_revolutions`` below, ``search_revolutions_above`` above;
   a fold of the family ends a direction); every zero of the end condition ``E(l_f)``
   (``dt_f/dl_f = E / lam0``) is polished by the free-``l_f`` shooting at the full tolerance and
   classified minimum / maximum; `search_table` lists them with the folds and says which published
   times (``[published]`` keys ending in ``hours``) are minima;
4. the shortest minimum is the solution, the other minima go to ``extra["_others"]``; the same
   transfer is shot again in the time form (``mee_time``) as a cross-check
   (``extra["time_form_check"]``) or, for a ``mee_time`` file, as the answer.

Measured on ``problems/geo_3N_14deg.toml`` (``lowthrust solve ... --method indirect``, 540 s; 162 s
since XLA compiles the integrator's loops as single functions, `lowthrust._jax`): 60 N
cold start 14.800364 h (1.046 rev); 1485 continuation steps to 3 N; minima 283.3256 h (l_f =
95.266, the paper's own l_k), 281.9747 h (l_f = 98.376, 15.157 rev, the shortest) and 283.7874 h
(l_f = 104.668); maxima 284.1628 h and 285.7707 h (l_f = 102.644: CGN 2003's 285.77 h is this
maximum); the family folds at l_f = 93.29 (14.35 rev).
"""

from __future__ import annotations

import dataclasses
import math
import time

import jax
import jax.numpy as jnp
import numpy as np

from .._jax import jacfwd_chunked
from ..flight import end_guess, target_residuals
from ..problem import Problem
from ..solution import Solution, Status, verify_solution
from .chain import PathEnd, run_chain
from .continuation import ContinuationResult, pseudo_arclength
from .options import make_integrator, read_options
from .output import build_solution
from .pmp import BoundaryProblem, scaled_model
from .shooting import ShootingResult, newton_gd


def _direction_basis():
    # control angles (theta, psi) of the directions +tau, -tau, +r, +n
    return jnp.array([[0.0, 0.0], [math.pi, 0.0], [0.5 * math.pi, 0.0], [0.0, 0.5 * math.pi]])


def direction_law(model):
    """The H-maximising thrust direction for an MEE model (either form; see the module docstring)."""
    lform = model.independent == "l"
    E = _direction_basis()

    def law(s, x, lam, k):
        F = jax.vmap(lambda u: model.rhs(s, x, u, k))(E)  # (4, n): the rates at the 4 directions
        hv = F @ lam
        if lform:
            den = 1.0 / F[:, 5]  # dl/dt
            num = hv * den  # lam · dx/dt
        else:
            den = jnp.ones(4)
            num = hv
        b = 0.5 * (num[0] + num[1])
        a = jnp.stack([0.5 * (num[0] - num[1]), num[2] - b, num[3] - b])
        e = 0.5 * (den[0] + den[1])
        c = jnp.stack([0.5 * (den[0] - den[1]), den[2] - e, den[3] - e])
        qa = e * e - jnp.dot(c, c)
        qb = e * b - jnp.dot(a, c)
        disc = jnp.maximum(qb * qb - qa * (b * b - jnp.dot(a, a)), 0.0)
        h = (qb + jnp.sqrt(disc)) / qa
        d = a - h * c
        theta = jnp.arctan2(d[1], d[0])
        psi = jnp.arctan2(d[2], jnp.sqrt(d[0] ** 2 + d[1] ** 2))
        return jnp.stack([theta, psi])

    return law


#: control samples written per revolution at least (`sample_cap`)
SAMPLES_PER_REVOLUTION = 256


def sample_cap(problem: Problem, opts: dict, revolutions: float) -> int:
    """The most control samples an extremal is written with: ``max_samples`` (2^16), or 256 a
    revolution when that is more, unless the file sets it. Why: a 609-revolution LEO raise's
    extremal written with 2^16 samples (108 a revolution) re-flew to a terminal residual of 6.7e-6,
    above auto's bar of 1e-6 (the cubic's error falls as the fourth power of the spacing)."""
    if "max_samples" in problem.solver_options("indirect"):
        return opts["max_samples"]
    return max(opts["max_samples"], int(SAMPLES_PER_REVOLUTION * revolutions))


#: the end search tightens its continuations' integration down to this (`search_ends`)
END_SEARCH_RTOL_MIN = 1e-13


class MeeTransfer:
    """The BVPs of one MEE minimum-time problem file as jitted functions of ``(z, p, roff)``.

    ``p = (thrust, end, tau)``: the thrust [N], the end (scaled independent variable; ignored when
    the end is free) and the Newton-homotopy parameter ``tau``: the residual is
    ``r(z) - (1 - tau) roff`` (``tau = 1``: the problem itself; ``roff = r(z0)`` makes ``z0`` the
    solution at ``tau = 0``). ``free`` (static) says whether the end is an unknown:
    ``z = (lam(6), s_f, lam0)``, else ``z = (lam(6), lam0)``.
    """

    def __init__(self, problem: Problem, opts: dict):
        self.problem, self.opts = problem, opts
        model = problem.model
        self.lform = model.independent == "l"
        k = np.asarray(problem.k, float)
        mu = k[0]
        Lu = float(problem.targets.get("p", problem.x0[0]))
        Tu = math.sqrt(Lu**3 / mu)
        self.Lu, self.Tu = Lu, Tu
        self.D = np.array([Lu, 1, 1, 1, 1, Tu if self.lform else 1.0])
        self.S = 1.0 if self.lform else Tu
        self.smodel = scaled_model(model, self.D, self.S)
        self.k = jnp.asarray(k)
        self.thrust = float(k[2])
        self.mass = float(k[1])
        self.x0 = jnp.asarray(problem.x0 / self.D)
        self.s0 = float(problem.s0 / self.S)
        self.law = direction_law(self.smodel)
        self.integrator = make_integrator(opts)
        self.continuation_rtol = opts["continuation_rtol"]
        self.coarse_integrator = make_integrator({**opts, "rtol": self.continuation_rtol,
                                                  "atol": self.continuation_rtol})
        self.m = sum(c.size for c in problem.conditions)  # residual components
        self._jit = {}
        D = jnp.asarray(self.D)
        # the final independent value in SI: a moving planet's conditions read the time
        self._g = lambda s, x: target_residuals(problem, D * x, self.k, s * self.S)
        self.phi = (lambda s, x: x[5]) if self.lform else (lambda s, x: s)

    # -- the generic problem, buildable inside a trace (every parameter may be a tracer)
    def bp(self, p, free, coarse=False, thrust=None) -> BoundaryProblem:
        """``thrust`` (a float) replaces ``p[0]`` by a compile-time constant: the extremal flow with a
        traced thrust costs twice as much per step (measured on the 3 N shot: 85 ms against 41 ms,
        before the small-loop compilation of `lowthrust._jax`),
        since nothing that depends on it can be folded."""
        end = p[1]
        k = self.k.at[2].set(p[0] if thrust is None else float(thrust))
        return BoundaryProblem(model=self.smodel, k=k, s0=self.s0, x0=self.x0, control_law=self.law,
                               terminal=self._g, m=self.m, end=end, free_end=free, phi=self.phi,
                               running_cost=False, normalise=True, transversality=self.opts["transversality"],
                               integrator=self.coarse_integrator if coarse else self.integrator)

    def functions(self, free, coarse=False, thrust=None):
        """``(res, rjp)``, jitted: ``res(z, p, gstar) -> (r, aux)`` and
        ``rjp(z, p, gstar) -> (r, Jz, Jp, aux)`` with ``Jp = ∂r/∂p`` (forward mode). With ``thrust``
        given, ``p[0]`` is ignored and the thrust is a constant of the compiled functions (``Jp``
        has a zero first column then): for every solve that does not vary the thrust."""
        key = (free, coarse, None if thrust is None else float(thrust))
        if key in self._jit:
            return self._jit[key]
        nz = 8 if free else 7

        def full(zp, roff):
            p = zp[nz:]
            r, aux = self.bp(p, free, coarse, thrust).residual_aux(zp[:nz])
            r = r - (1.0 - p[2]) * roff
            return r, (r, aux)

        jfull = jacfwd_chunked(full, has_aux=True)  # tangents 4 at a time: see jacfwd_chunked

        def rjp(z, p, gstar):
            J, (r, aux) = jfull(jnp.concatenate([z, p]), gstar)
            return r, J[:, :nz], J[:, nz:], aux

        def res(z, p, roff):
            r, aux = self.bp(p, free, coarse, thrust).residual_aux(z)
            return r - (1.0 - p[2]) * roff, aux

        out = (jax.jit(res), jax.jit(rjp))
        self._jit[key] = out
        return out

    def p(self, thrust=None, end=0.0, tau=1.0):
        return jnp.array([self.thrust if thrust is None else thrust, end, tau], float)

    def zero_offset(self, free=True):
        return jnp.zeros(8 if free else 7)

    def shoot(self, z0, p, gstar=None, free=True, tol=None, max_iter=None, progress=None) -> ShootingResult:
        res, rjp = self.functions(free, thrust=float(p[0]))  # the thrust does not vary in a shooting
        gstar = self.zero_offset(free) if gstar is None else gstar
        p = jnp.asarray(p, float)

        def rj(z):
            r, Jz, Jp, aux = rjp(jnp.asarray(z), p, gstar)
            return r, Jz, aux

        def res_(z):
            return res(jnp.asarray(z), p, gstar)

        return newton_gd(rj, z0, residual=res_, tol=tol or self.opts["tolerance"],
                         max_iter=max_iter or self.opts["max_iterations"], progress=progress,
                         floor=None if tol else CROSS_CHECK_ACCEPT)

    def tighten_continuation(self, factor: float) -> bool:
        """The continuations' integration tolerance divided by ``factor`` (not below
        ``END_SEARCH_RTOL_MIN``); False when it is there already."""
        rtol = max(self.continuation_rtol / factor, END_SEARCH_RTOL_MIN)
        if rtol >= self.continuation_rtol:
            return False
        self.continuation_rtol = rtol
        self.coarse_integrator = make_integrator({**self.opts, "rtol": rtol, "atol": rtol})
        self._jit = {key: f for key, f in self._jit.items() if not key[1]}  # the coarse functions again
        return True

    def continuation(self, z0, path, dpath, free, gstar=None, *, step, label, stop_at_fold=False, record=None,
                     progress=None, max_step=None, tol=None, thrust=None) -> ContinuationResult:
        """Pseudo-arclength along ``p = path(sigma)``, sigma from 0 to 1 (``dpath`` its derivative), at the
        continuation tolerance (``continuation_rtol``). ``thrust``: the path's constant thrust, if it
        is one (compiled as a constant, see `bp`)."""
        res, rjp = self.functions(free, coarse=True, thrust=thrust)
        gstar = self.zero_offset(free) if gstar is None else gstar

        def F(z, sigma):
            r, Jz, Jp, aux = rjp(jnp.asarray(z), jnp.asarray(path(sigma), float), gstar)
            return np.asarray(r), np.asarray(Jz), np.asarray(Jp) @ np.asarray(dpath(sigma)), aux

        def R(z, sigma):
            r, aux = res(jnp.asarray(z), jnp.asarray(path(sigma), float), gstar)
            return np.asarray(r), aux

        return pseudo_arclength(F, z0, 0.0, 1.0, res=R, step=step, max_step=max_step,
                                tol=tol or self.opts["continuation_corrector_tolerance"],
                                max_steps=self.opts["continuation_max_steps"], stop_at_fold=stop_at_fold,
                                record=record, progress=progress, label=label)

    # -- layout and units
    def unknowns_from_costates(self, estimate: dict, end: float) -> np.ndarray:
        """Shooting unknowns ``(lam(s0), l_f, lam0)`` of the free-end problem from a costate estimate
        (``extra["costate_estimate"]`` of a direct solution or a guidance law: SI, ``lam0 = -1`` for
        the final time in seconds). In canonical units the objective is ``t_f / Tu`` and the state
        ``x / D``, so ``lam_c = lam D / Tu``; then normalised to ``|lam_c(s0)| = 1``
        (`pmp.Layout.unknowns_from_costates`)."""
        return self.bp(self.p(), True).layout.unknowns_from_costates(estimate, end, state_scale=self.D,
                                                                     objective_scale=self.Tu, s_scale=self.S)

    @staticmethod
    def to_free(z_fixed, end):
        return np.concatenate([np.asarray(z_fixed)[:6], [end], np.asarray(z_fixed)[6:]])

    @staticmethod
    def to_fixed(z_free):
        return np.concatenate([np.asarray(z_free)[:6], np.asarray(z_free)[7:]])

    def hours(self, aux):
        return float(aux["objective"]) * self.Tu / 3600.0

    def revolutions(self, end):
        """Revolutions of the transfer: ``(l_f - l0) / 2 pi`` (longitude form)."""
        return (float(end) - self.s0) / (2 * math.pi)

    def admissible(self, r: ShootingResult, free=True, accept: float = 0.0) -> bool:
        """A normal extremal: converged (or, with ``accept``, a residual at most that, whatever the
        name of the shooting's stop), ``lam0 < 0``, an end after the start."""
        lam0 = float(r.z[7] if free else r.z[6])
        solved = r.converged or (accept > 0 and r.residual_norm <= accept)
        return solved and lam0 < 0 and (not free or float(r.z[6]) > self.s0)

    def end_guess(self, thrust):
        """The file's rule for the end (e.g. ``l_k = 0.1689 / a0 + l0``) at ``thrust``, scaled."""
        prob = self.problem
        if thrust != self.thrust:
            prob = dataclasses.replace(prob, constants=dict(prob.constants, thrust=float(thrust)))
        return float(end_guess(prob)) / self.S

    def signed_starts(self, count, seed):
        """Random unit costates with the signs of ``-∂t_f/∂x`` where they are known: ``lam_p > 0``
        (a larger p shortens the transfer), ``lam_e, lam_i`` opposite to the initial
        eccentricity / inclination components, ``lam_t < 0`` (longitude form); the rest free."""
        rng = np.random.default_rng(seed)
        x0 = np.asarray(self.problem.x0)
        out = []
        for _ in range(count):
            lam = rng.standard_normal(6)
            lam[0] = abs(lam[0])
            for j in (1, 2, 3, 4):
                if abs(x0[j]) > 1e-12:
                    lam[j] = -np.sign(x0[j]) * abs(lam[j])
                else:
                    lam[j] *= 0.3
            if self.lform:
                lam[5] = -abs(lam[5])
            out.append(lam / np.linalg.norm(lam))
        return out


# --------------------------------------------------------------------------------------------
# The chain


def cold_start(tr: MeeTransfer, thrust, progress, starts=None) -> list[ShootingResult]:
    """Newton homotopy from flown extremals: for each start ``lam`` (`MeeTransfer.signed_starts`),
    with the end at the file's guess and ``lam0 = lam_t(l_f)``, the residual ``r(z) - (1 - tau)
    r(z0)`` of the free-end problem is solved by ``z0`` at ``tau = 0``; pseudo-arclength continues
    ``tau`` to 1 (through folds of ``tau``, logged: an artificial homotopy, not a physical family).
    Returns the normal extremals found (the first success ends it)."""
    opts = tr.opts
    res_free, _ = tr.functions(True, thrust=thrust)
    e0 = tr.end_guess(thrust)
    found = []
    lams = starts if starts is not None else tr.signed_starts(opts["multistart"], opts["seed"])
    progress(f"indirect/mee: cold start at {thrust:g} N, end guess {e0:.4f}: Newton homotopy from up to "
             f"{len(lams)} flown extremals")
    p0 = tr.p(thrust, 0.0, 1.0)
    for i, lam in enumerate(lams):
        z = np.concatenate([lam, [e0, -0.5]])
        r, aux = res_free(jnp.asarray(z), p0, tr.zero_offset())
        if int(aux["status"]) != 0:
            progress(f"  start {i}: the flight fails (escapes or the step budget ends); next")
            continue
        zf = np.asarray(aux["zf"])
        lam0 = zf[6 + 5] if tr.lform else -float(aux["H_f"])
        if lam0 >= 0:
            progress(f"  start {i}: lam0 = {lam0:.3g} >= 0 (not a minimum-time extremal); next")
            continue
        z = np.concatenate([lam, [e0, lam0]])
        roff = res_free(jnp.asarray(z), p0, tr.zero_offset())[0]

        def path(sig):
            return np.array([thrust, 0.0, sig])

        cont = tr.continuation(z, path, lambda s: np.array([0.0, 0.0, 1.0]), True, roff,
                               step=0.05, label=f"start {i} Newton homotopy", progress=progress, thrust=thrust)
        if not cont.reached:
            progress(f"  start {i}: {cont.message}")
            continue
        r = tr.shoot(cont.z, tr.p(thrust))
        if tr.admissible(r):
            progress(f"  start {i}: t_f = {tr.hours(r.aux):.6f} h, end = {r.z[6]:.6f}, |r| = {r.residual_norm:.1e}")
            found.append(r)
            break
        progress(f"  start {i}: reached tau = 1 but {r.status}, lam0 = {r.z[7]:.3g}; next")
    return found


def search_ends(tr: MeeTransfer, thrust, z_fixed, end0, below, above, progress, max_extrema=None, step=None):
    """Trace the fixed-end family from ``end0`` down to ``end0 - below`` and up to ``end0 + above``
    (pseudo-arclength in the end; a fold stops a direction and is logged: the family turns back,
    e.g. too few revolutions for the thrust) and polish every zero of the end condition (a
    stationary end of ``t_f(l_f)``) by the free-end shooting at the full tolerance.

    Returns ``(stationary points sorted by t_f, the traced path ordered by the end, the folds)``;
    each point is a dict with end, hours, revolutions, kind ("minimum" / "maximum"), admissible,
    and the `ShootingResult` under "result"."""
    step = step or tr.opts["search_step"]

    def record(z, sigma, aux):
        return {"end": float(aux["s_f"]), "hours": tr.hours(aux), "E": float(aux["end_condition"]),
                "z": np.asarray(z).copy(), "lam0": float(z[6])}

    paths, folds = [], []
    for a, b in ((end0, end0 + above), (end0, max(end0 - below, tr.s0 + 0.1))):
        span = b - a
        if abs(span) < 1e-9:
            paths.append([])
            continue

        def path(sig, a=a, span=span):
            return np.array([thrust, a + sig * span, 1.0])

        def dpath(sig, span=span):
            return np.array([0.0, span, 0.0])

        while True:
            cont = tr.continuation(z_fixed, path, dpath, False, step=step / abs(span),
                                   max_step=4 * step / abs(span), label=f"end continuation {a:.3f} -> {b:.3f}",
                                   record=record, progress=progress, stop_at_fold=True, thrust=thrust)
            # a stall early on the path is the coarse flight's noise above the corrector's tolerance
            # (measured: a 61-revolution LEO raise stalled both ways within 0.06 of the path at rtol
            # 1e-9, one minimum found; at 1e-11 the search traced them: 5 minima, the shortest 0.08 %
            # lower); tightened a hundredfold, at most to END_SEARCH_RTOL_MIN, and traced again
            if not (cont.status == "stalled" and cont.tau < 0.5 and tr.tighten_continuation(100.0)):
                break
            progress(f"  {cont.message}; traced again with the continuation's integration tolerance "
                     f"{tr.continuation_rtol:g}")
        progress(f"  {cont.message}; {len(cont.path)} points")
        folds += [{"end": float(path(f["tau"])[1]), "revolutions": tr.revolutions(path(f["tau"])[1])}
                  for f in cont.folds]
        paths.append(cont.path)
    path_all = paths[1][::-1] + paths[0][1:]
    extrema = []
    for a, b in zip(path_all[:-1], path_all[1:]):
        if not (a["E"] == 0 or np.sign(a["E"]) != np.sign(b["E"])):
            continue
        w = a["E"] / (a["E"] - b["E"]) if a["E"] != b["E"] else 0.0
        zg = (1 - w) * a["z"] + w * b["z"]
        eg = (1 - w) * a["end"] + w * b["end"]
        r = tr.shoot(tr.to_free(zg, eg), tr.p(thrust))
        if not r.converged:
            progress(f"  stationary end near {eg:.5f}: polishing failed ({r.message})")
            continue
        if any(abs(float(r.z[6]) - e["end"]) < 1e-7 for e in extrema):
            continue
        # dJ/ds_f = E / lam0 (pmp): a minimum where it changes from negative to positive
        lo, hi = (a, b) if a["end"] < b["end"] else (b, a)
        d_lo, d_hi = lo["E"] / lo["lam0"], hi["E"] / hi["lam0"]
        kind = "minimum" if d_lo < 0 < d_hi else ("maximum" if d_lo > 0 > d_hi else "inflection")
        entry = {"end": float(r.z[6]), "hours": tr.hours(r.aux), "revolutions": tr.revolutions(r.z[6]),
                 "kind": kind, "admissible": tr.admissible(r), "result": r}
        extrema.append(entry)
        progress(f"  stationary end {entry['end']:.6f} ({entry['revolutions']:.3f} rev): t_f = "
                 f"{entry['hours']:.6f} h, {kind}")
        if max_extrema and sum(e["kind"] == "minimum" and e["admissible"] for e in extrema) >= max_extrema:
            break
    extrema.sort(key=lambda e: e["hours"])
    return extrema, path_all, folds


def search_edge(extrema, path, lo, hi, step) -> str:
    """A message when the end search's best lies at an edge of the range it searched, else "".

    ``lo, hi``: the range of final longitudes searched; ``step``: the search's step. The best is
    at an edge when the traced ``t_f(l_f)`` at an end of the path that reached the range limit
    (not stopped by a fold) is lower than every admissible stationary point found, or when the shortest
    minimum lies within a step of the limit: a shorter transfer may then lie outside the range."""
    minima = [e for e in extrema if e["kind"] == "minimum" and e["admissible"]]
    # the shortest extremal of any kind: the edge matters only when its flight is shorter still (a
    # 0.68-revolution circularisation at 50 N: its free-end optimum, 1.176731 h, a fold of the
    # family 2e-4 rad away, classed an inflection; against no minimum, the upper edge's 2.81 h was
    # "a shorter transfer beyond the range", and auto kept the direct answer, 1.6e-4 above it)
    best = min((e["hours"] for e in extrema if e["admissible"]), default=math.inf)
    found = []
    for edge, limit, where, key in ((path[0], lo, "lower", "search_revolutions"),
                                    (path[-1], hi, "upper", "search_revolutions_above")) if path else ():
        if abs(edge["end"] - limit) > 0.5 * step:
            continue  # that direction stopped before its limit (a fold): no edge there
        near = [e for e in minima if abs(e["end"] - limit) <= step and e["hours"] <= best]
        if edge["hours"] < best or near:
            found.append((edge["hours"], limit, where, key))
    if not found:
        return ""
    hours, limit, where, key = min(found)
    return (f"the end search's best lies at the {where} edge of its range (l_f = {limit:.4f}: t_f = {hours:.6f} h"
            + (f", best minimum {best:.6f} h" if math.isfinite(best) else "")
            + f"): a shorter transfer may lie beyond it; widen [solver.indirect] {key}")


def thrust_continuation(tr: MeeTransfer, z_free, P0, P1, progress, kappa=None):
    """From the free-end extremal ``z_free`` at thrust ``P0`` to thrust ``P1`` with the end fixed
    along ``l_f - l0 = (e0 - l0) (P0 / P)^kappa`` (log-thrust parameter, ``kappa`` the option
    ``continuation_end_exponent``), pseudo-arclength with folds refused (a fold stops it: never a
    jump to another family). The end reached is ``path(1)[1]``."""
    e0 = float(z_free[6])
    s0 = tr.s0
    kappa = tr.opts["continuation_end_exponent"] if kappa is None else kappa
    lr = math.log(P1 / P0)
    e1 = s0 + (e0 - s0) * (P0 / P1) ** kappa

    def path(sig):
        P = P0 * math.exp(sig * lr)
        return np.array([P, s0 + (e0 - s0) * (P0 / P) ** kappa, 1.0])

    def dpath(sig):
        P = P0 * math.exp(sig * lr)
        e = s0 + (e0 - s0) * (P0 / P) ** kappa
        return np.array([P * lr, -(e - s0) * kappa * lr, 0.0])

    def record(z, sig, aux):
        q = path(sig)
        return {"sigma": float(sig), "thrust": float(q[0]), "end": float(q[1]), "hours": tr.hours(aux),
                "E": float(aux["end_condition"])}

    progress(f"indirect/mee: thrust continuation {P0:g} N -> {P1:g} N, end {e0:.4f} -> {e1:.4f} "
             f"(kappa = {kappa:.4f})")
    cont = tr.continuation(tr.to_fixed(z_free), path, dpath, False, step=tr.opts["continuation_step"],
                           label="thrust continuation", stop_at_fold=True, record=record, progress=progress)
    for pt in cont.path[:: max(1, len(cont.path) // 12)]:
        progress(f"    thrust {pt['thrust']:8.4f} N  end {pt['end']:9.4f}  t_f {pt['hours']:10.4f} h")
    progress(f"  {cont.message} ({cont.steps} steps, {cont.rejected} refused)")
    cont.end = e1
    return cont


__all__ = ["MeeTransfer", "cold_start", "direction_law", "search_ends", "solve", "supports"]


def supports(problem: Problem) -> bool:
    return problem.model.name in ("mee_longitude", "mee_time") and problem.objective.name == "final_time" \
        and problem.final.free


def longitude_problem(problem: Problem, opts: dict | None = None) -> Problem:
    """The ``mee_longitude`` twin of a ``mee_time`` problem (same data; l independent, t a state)."""
    from ..models import MEE_LONGITUDE
    from ..problem.spec import FinalSpec

    x0 = np.asarray(problem.x0, float)
    f = problem.final
    coef = f.guess_inverse_acceleration
    if coef is None:  # the file gives its end in time: the longitude form takes the paper's rule
        coef = (opts or read_options(problem))["end_guess_inverse_acceleration"]
    final = FinalSpec(free=True, guess_inverse_acceleration=coef)
    return dataclasses.replace(problem, model=MEE_LONGITUDE, s0=float(x0[5]),
                               x0=np.concatenate([x0[:5], [problem.s0]]), final=final)


def time_problem(problem: Problem, t_f_guess: float) -> Problem:
    """The ``mee_time`` twin of a ``mee_longitude`` problem (end guess: the given final time)."""
    from ..models import MEE_TIME
    from ..problem.spec import FinalSpec

    x0 = np.asarray(problem.x0, float)
    return dataclasses.replace(problem, model=MEE_TIME, s0=float(x0[5]), x0=np.concatenate([x0[:5], [problem.s0]]),
                               final=FinalSpec(free=True, guess=float(t_f_guess)))


def search_table(problem, tr, extrema, path, folds, say):
    """The global search as data (and printed): every stationary final longitude with its time,
    revolutions and kind; the folds; the traced t_f(l_f); and, for each published time of the
    file (``[published]`` numbers whose key ends in ``hours``), the nearest stationary point and
    whether the published value is a minimum."""
    rows = [{"final_longitude": e["end"], "final_time_hours": e["hours"], "revolutions": e["revolutions"],
             "kind": e["kind"], "normal": e["admissible"]} for e in sorted(extrema, key=lambda e: e["end"])]
    say("indirect/mee: stationary points of t_f(l_f)")
    say("    l_f [rad]     revolutions   t_f [h]        kind")
    for r in rows:
        say(f"    {r['final_longitude']:10.6f}   {r['revolutions']:9.4f}   {r['final_time_hours']:12.6f}   {r['kind']}")
    for f in folds:
        say(f"    fold of the family at l_f = {f['end']:.6f} ({f['revolutions']:.4f} revolutions)")
    published = []
    for key, value in (problem.published or {}).items():
        if key.endswith("hours") and isinstance(value, (int, float)) and rows:
            near = min(rows, key=lambda r: abs(r["final_time_hours"] - value))
            verdict = (f"the {near['kind']} at l_f = {near['final_longitude']:.4f}"
                       if abs(near["final_time_hours"] - value) < 0.01 else "not a stationary point found")
            shorter = min((r["final_time_hours"] for r in rows if r["kind"] == "minimum"), default=None)
            published.append({"key": key, "hours": float(value), "matches": verdict,
                              "shortest_minimum_hours": shorter})
            say(f"    published {key} = {value} h: {verdict}")
    return {"stationary": rows, "folds": folds,
            "path": [{k: v for k, v in pt.items() if k != "z"} for pt in path], "published": published,
            "continuation_rtol": tr.continuation_rtol}


# --------------------------------------------------------------------------------------------
# The chain as strategy objects (`chain.run_chain`): starts, then the thrust continuation and the
# end search as paths, then the shortest transfer as the finish


@dataclasses.dataclass
class _Run:
    """One solve's context for the chain's strategies: the file's problem and its longitude form,
    the transfer, options, the given solution, the thrust and end guess, the chain's log (the
    answer's ``extra["chain"]``; its ``seconds`` are the stages' wall times, compilation included)."""

    problem: Problem
    lprob: Problem
    tr: MeeTransfer
    opts: dict
    init: object
    say: object
    t0: float
    log: dict
    label: str = "indirect/mee"
    no_start: str = "no start gave an extremal"

    @property
    def timing(self) -> dict:
        return self.log["seconds"]

    def timed(self, phase, fn, *args, **kw):
        t = time.perf_counter()
        try:
            return fn(*args, **kw)
        finally:
            self.timing[phase] = self.timing.get(phase, 0.0) + time.perf_counter() - t

    def failure(self, message):
        return _failure(self.problem, self.tr, message, self.t0)


@dataclasses.dataclass
class _Family:
    """Where the chain is: the free-end minima ``found`` at the file's thrust, or (none found yet)
    a fixed-end extremal ``z_fixed`` at the end ``end`` and thrust ``thrust``; ``edge`` is the end
    search's message when its best lies at an edge of its range (`search_edge`)."""

    found: list
    z_fixed: np.ndarray | None = None
    end: float = math.nan
    thrust: float = math.nan
    edge: str = ""


def _from_estimate(ctx: _Run, sol, what) -> _Family | None:
    """Shooting from a direct solution's costate estimate: the free-end extremal, or the fixed-end
    one at the estimate's end when only that converges (the end search then goes on from it)."""
    tr, say, P1 = ctx.tr, ctx.say, ctx.tr.thrust
    estimate = sol.extra.get("costate_estimate") if sol is not None else None
    if not estimate or sol.model != ctx.lprob.model.name:
        return None
    z0 = tr.unknowns_from_costates(estimate, float(sol.independent["end"]))
    say(f"indirect/mee: starting from the costate estimate of {what} ({estimate.get('source')}, "
        f"stationarity residual {estimate.get('stationarity_residual', float('nan')):.1e})")
    r = ctx.timed("shooting_from_estimate", tr.shoot, z0, tr.p(P1))
    ctx.log["chain"] = f"from the costate estimate of {what} ({estimate.get('source')})"
    if tr.admissible(r):
        say(f"indirect/mee: shooting from the estimate: converged, residual "
            f"{r.residual_norm:.1e}, t_f = {tr.hours(r.aux):.6f} h, l_f = {float(r.z[6]):.6g}")
        return _Family([r], thrust=P1)
    # the free end is the ill-conditioned unknown (GEO 1.5 N: the free-end shooting stalls at
    # 1.3e-4, the fixed-end one at the estimate's end converges in 17 s): the end search then
    # starts from that fixed-end extremal, as after the thrust continuation
    end = float(z0[6])
    rf = ctx.timed("shooting_from_estimate", tr.shoot, tr.to_fixed(z0), tr.p(P1, end), free=False)
    fixed = tr.admissible(rf, free=False)
    if fixed:
        ctx.log["chain"] += ", its end fixed, then the end search"
    say(f"indirect/mee: free-end shooting from the estimate: {r.status}, residual {r.residual_norm:.1e}; "
        f"with its end fixed at {end:.6g}: {rf.status}, residual {rf.residual_norm:.1e}"
        + ("" if fixed else "; falling back to the default chain"))
    return _Family([], np.asarray(rf.z), end, P1) if fixed else None


@dataclasses.dataclass(frozen=True)
class GivenUnknowns:
    """Start: the given solution's own shooting unknowns (an indirect answer of this form)."""

    name: str = "given shooting unknowns"

    def run(self, ctx: _Run) -> _Family | None:
        given = (ctx.init.extra.get("shooting_unknowns") if ctx.init is not None else None) or []
        if len(given) != 8 or ctx.init.model != ctx.lprob.model.name:
            return None
        ctx.say("indirect/mee: starting from the given solution's shooting unknowns")
        r = ctx.tr.shoot(np.asarray(given), ctx.tr.p(ctx.tr.thrust))
        return _Family([r], thrust=ctx.tr.thrust) if ctx.tr.admissible(r) else None


@dataclasses.dataclass(frozen=True)
class GivenCostates:
    """Start: the costate estimate of the given solution (`_from_estimate`); a guidance result
    (Q-law) is a trajectory, not an extremal: its Lyapunov-gradient costates are too rough to shoot
    from (measured: no convergence in 120 s on 3 N), so the direct method runs from it first and
    its discrete adjoint is the seed (Q-law -> MLM -> shooting)."""

    name: str = "given solution's costates"

    def run(self, ctx: _Run) -> _Family | None:
        init, problem = ctx.init, ctx.problem
        if (init is not None and init.method != "mlm" and problem.model.name == "mee_longitude"
                and init.model == problem.model.name):
            from ..direct.mlm import solve_mlm

            ctx.say(f"indirect/mee: the given solution is a {init.method} result ({init.status}), not an "
                    "extremal: the direct method (MLM) from it first, for costates to shoot from")
            init = solve_mlm(problem, init=init, progress=None)
            ctx.say(f"indirect/mee: MLM from it: {init.status}, t_f = {init.objective['value'] / 3600:.6f} h, "
                    f"l_k = {init.independent['end']:.6g}, {init.iterations} iterations")
        return _from_estimate(ctx, init, "the given solution")


@dataclasses.dataclass(frozen=True)
class GuidanceChain:
    """Start, many revolutions and no given solution (``many_revolution_start = "guidance"``):
    Q-law, then the MLM from its flight, then shooting from the MLM's costates (`guidance_start`)."""

    name: str = "guidance -> MLM"

    def run(self, ctx: _Run) -> _Family | None:
        opts, revs = ctx.opts, ctx.log["revolutions_guess"]
        # also after a given solution whose costates did not shoot (the starts before this one):
        # the guidance chain is the robust start of a many-revolution transfer
        if revs <= opts["cold_start_max_revolutions"] or opts["many_revolution_start"] != "guidance":
            return None
        ctx.say(f"indirect/mee: {revs:.1f} revolutions guessed: the guidance chain starts it (Q-law, then the "
                "MLM for costates to shoot from; [solver.indirect] many_revolution_start)")
        guided = ctx.timed("guidance_and_mlm", guidance_start, ctx.lprob, opts, ctx.say, ctx.lprob is ctx.problem)
        ctx.log["guidance"] = {"mlm_status": guided.status,
                               "mlm_final_time_hours": guided.objective["value"] / 3600.0,
                               "mlm_iterations": guided.iterations, "mlm_end": float(guided.independent["end"])}
        return _from_estimate(ctx, guided, "the guidance -> MLM chain")


@dataclasses.dataclass(frozen=True)
class ColdStart:
    """Start, a short transfer (the end guess at most ``cold_start_max_revolutions``): `cold_start`
    at the file's thrust."""

    name: str = "cold start"

    def run(self, ctx: _Run) -> _Family | None:
        if ctx.log["revolutions_guess"] > ctx.opts["cold_start_max_revolutions"]:
            return None
        found = ctx.timed("cold_start", cold_start, ctx.tr, ctx.tr.thrust, ctx.say)
        ctx.log["chain"] = "cold start"
        return _Family(found, thrust=ctx.tr.thrust) if found else None


@dataclasses.dataclass(frozen=True)
class EasyThrustStart:
    """Start, the last resort: `cold_start` at the easy thrust (the acceleration
    ``continuation_start_acceleration``, at least twice the file's thrust for a short transfer);
    the thrust continuation brings it to the file's thrust."""

    name: str = "cold start at an easy thrust"

    def run(self, ctx: _Run) -> _Family | None:
        tr, opts, P1 = ctx.tr, ctx.opts, ctx.tr.thrust
        P0 = opts["continuation_start_acceleration"] * tr.mass
        if ctx.log["revolutions_guess"] <= opts["cold_start_max_revolutions"] or P0 <= P1:
            P0 = max(P0, 2.0 * P1)
        start = ctx.timed("cold_start", cold_start, tr, P0, ctx.say)
        if not start:
            ctx.no_start = f"no extremal found by the cold start at the easy thrust {P0:g} N: raise " \
                           "[solver.indirect] multistart"
            return None
        return _Family([], np.asarray(start[0].z), float(start[0].z[6]), P0)


@dataclasses.dataclass(frozen=True)
class ThrustContinuation:
    """Path: from an extremal at another thrust to the file's (`thrust_continuation`, one retry
    with a larger end exponent); nothing to do for a start at the file's thrust."""

    name: str = "continuation"

    def run(self, ctx: _Run, fam: _Family) -> PathEnd:
        tr, say, P1, P0 = ctx.tr, ctx.say, ctx.tr.thrust, fam.thrust
        if P0 == P1:
            return PathEnd(fam, True, "", skipped=True)
        cont = thrust_continuation(tr, fam.z_fixed, P0, P1, say)
        if not cont.reached:
            kappa = ctx.opts["continuation_end_exponent"] + 0.05
            say(f"indirect/mee: {cont.message}; retrying with the end exponent {kappa:g}")
            cont = thrust_continuation(tr, fam.z_fixed, P0, P1, say, kappa=kappa)
        ctx.log["chain"] = f"cold start at {P0:g} N, thrust continuation to {P1:g} N"
        ctx.log["thrust_continuation"] = {
            "status": cont.status, "message": cont.message, "steps": cont.steps, "rejected": cont.rejected,
            "folds": [f["tau"] for f in cont.folds], "path": [dict(pt) for pt in cont.path]}
        if not cont.reached:
            return PathEnd(fam, False, f"thrust continuation: {cont.message}", cont.message)
        return PathEnd(_Family([], np.asarray(cont.z), cont.end, P1), True,
                       f"thrust continuation to {P1:g} N: {cont.message}")


@dataclasses.dataclass(frozen=True)
class EndSearch:
    """Path: the search over the final longitude at the file's thrust (`search_ends`) from the
    fixed-end extremal, or around the minimum found (``global_search``); nothing to do for a
    minimum found when ``global_search`` is off."""

    name: str = "global_search"

    def run(self, ctx: _Run, fam: _Family) -> PathEnd:
        tr, opts, say = ctx.tr, ctx.opts, ctx.say
        if fam.found and not opts["global_search"]:
            return PathEnd(fam, True, "", skipped=True)
        z_fixed, end = (fam.z_fixed, fam.end) if not fam.found else \
            (tr.to_fixed(fam.found[0].z), float(fam.found[0].z[6]))
        below = opts["search_revolutions"] * 2 * math.pi
        above = opts["search_revolutions_above"] * 2 * math.pi
        extrema, path, folds = search_ends(tr, tr.thrust, z_fixed, end, below, above, say,
                                           max_extrema=None if opts["global_search"] or fam.found else 1)
        ctx.log["global_search"] = search_table(ctx.problem, tr, extrema, path, folds, say)
        edge = search_edge(extrema, path, max(end - below, tr.s0 + 0.1), end + above, opts["search_step"]) \
            if opts["global_search"] else ""
        found = [e["result"] for e in extrema if e["admissible"] and e["kind"] == "minimum"] or fam.found
        if not found:
            msg = "the end search found no minimum along the traced family"
            return PathEnd(fam, False, msg, msg)
        n = len(found)
        return PathEnd(_Family(found, thrust=tr.thrust, edge=edge), True,
                       f"end search: {n} {'minimum' if n == 1 else 'minima'}")


@dataclasses.dataclass(frozen=True)
class ShortestTransfer:
    """Finish: the minima as solutions (the shortest the answer, the others in ``others``), the
    same transfer shot in the other form (`_other_form`: the cross-check of a longitude file, the
    answer of a time file), an end search's edge reported as not converged."""

    def run(self, ctx: _Run, fam: _Family) -> Solution:
        problem, lprob, tr, opts, say, log = ctx.problem, ctx.lprob, ctx.tr, ctx.opts, ctx.say, ctx.log
        found = sorted(fam.found, key=lambda r: float(r.aux["objective"]))
        bp = tr.bp(tr.p(tr.thrust), True)
        sols = []
        for rank, r in enumerate(found):
            extra = {"extremal_rank": rank + 1, "revolutions": tr.revolutions(r.z[6]),
                     "final_time_hours": tr.hours(r.aux)}
            if rank == 0:
                extra["chain"] = {k: v for k, v in log.items() if k != "global_search"}
                extra["global_search"] = log.get("global_search", {})
            sols.append(build_solution(lprob, bp, r, state_scale=tr.D, s_scale=tr.S,
                                       control_tol=opts["control_tolerance"],
                                       n_max=sample_cap(problem, opts, tr.revolutions(r.z[6])),
                                       angle_controls=(0,), wall_time=time.perf_counter() - ctx.t0,
                                       message=r.message, extra=extra))
        best = sols[0]
        # the other form: cross-check (longitude file) or the answer itself (time file)
        cross = ctx.timed("time_form_check", _other_form, problem, lprob, tr, found[0], best, opts, say)
        if problem.model.name == "mee_time":
            if cross is None:
                return ctx.failure("the time-form shooting from the longitude-form extremal failed")
            # the answer is the time form's; the chain that found it and the search stay with it
            found_by = sols[0].extra
            best = cross.with_extra(chain=found_by.get("chain", {}), global_search=found_by.get("global_search", {}))
            sols = [best]
        elif cross is not None:
            best = best.with_extra(time_form_check={
                "final_time_hours": cross.extra["final_time_hours"],
                "relative_difference": abs(cross.objective["value"] - best.objective["value"]) /
                best.objective["value"],
                "residual": cross.extra["shooting_residual_norm"]})
        others = tuple(o.with_(verification=verify_solution(o)) for o in sols[1:])
        best = best.with_(others=others, wall_time=time.perf_counter() - ctx.t0)
        # the minima found (a time-form answer writes only the shortest, as the time form's extremal)
        n_min = len(found)
        say(f"indirect/mee: shortest t_f = {best.extra['final_time_hours']:.6f} h "
            f"({best.extra['revolutions']:.3f} revolutions); {n_min} {'minimum' if n_min == 1 else 'minima'} found"
            + ("" if len(sols) == n_min else f", {len(sols)} written"))
        if fam.edge:  # not an answer to "the shortest transfer": say so, do not report converged
            say(f"indirect/mee: {fam.edge}")
            best = best.with_extra(global_search={**best.extra.get("global_search", {}), "edge": fam.edge})
            best = best.with_(status=Status.AT_SEARCH_EDGE, message=f"{fam.edge}; {best.message}")
        return best


STARTS = (GivenUnknowns(), GivenCostates(), GuidanceChain(), ColdStart(), EasyThrustStart())
PATHS = (ThrustContinuation(), EndSearch())


def solve(problem: Problem, *, init=None, progress=print, **overrides):
    """The whole chain (module docstring) with the file's options, run by `chain.run_chain`: the
    `STARTS` in turn, the `PATHS` (thrust continuation, end search), the `ShortestTransfer`."""
    t0 = time.perf_counter()
    say = progress or (lambda *a: None)
    opts = read_options(problem, overrides)
    lprob = problem if problem.model.name == "mee_longitude" else longitude_problem(problem, opts)
    tr = MeeTransfer(lprob, opts)
    e1 = tr.end_guess(tr.thrust)
    log = {"thrust": tr.thrust, "end_guess": e1, "revolutions_guess": tr.revolutions(e1), "seconds": {}}
    ctx = _Run(problem, lprob, tr, opts, init, say, t0, log)
    return run_chain(STARTS, PATHS, ShortestTransfer(), ctx, say)


def guidance_start(lprob: Problem, opts, say, own_grid: bool):
    """Q-law guidance, then the MLM from its flight: a direct solution of the longitude form whose
    discrete adjoint is the costate estimate the shooting starts from (the chain of README's 3 N
    case, Q-law -> MLM -> shooting). A longitude-form file keeps its own control grid; a time-form
    file's step is in seconds, so the MLM runs on ``guidance_control_step`` radians of longitude
    (fixed grid: nodes phase-locked to the orbit)."""
    from ..direct.mlm import solve_mlm
    from ..guidance.qlaw import solve_qlaw

    t = time.perf_counter()
    gprob = lprob if own_grid else dataclasses.replace(lprob, step=float(opts["guidance_control_step"]), grid="fixed")
    def sub(stage):  # the stages' own progress lines, indented under the chain's
        return (lambda m: say(f"  {stage}: {m}")) if say else None

    guess = solve_qlaw(gprob, progress=sub("qlaw"))
    say(f"indirect/mee: Q-law: {guess.status}, t = {guess.objective['value'] / 3600.0:.4f} h, "
        f"l = {float(guess.independent['end']):.6g} ({time.perf_counter() - t:.1f} s)")
    t = time.perf_counter()
    direct = solve_mlm(gprob, init=guess, progress=sub("mlm"))
    say(f"indirect/mee: MLM from it: {direct.status}, t_f = {direct.objective['value'] / 3600.0:.6f} h, "
        f"l_k = {float(direct.independent['end']):.6g}, {direct.iterations} iterations "
        f"({time.perf_counter() - t:.1f} s)")
    return direct


#: the time-form shooting from a longitude-form extremal is accepted at this residual (its own
#: tolerance is the file's, 1e-12 by default: a stop just above it still holds the extremal); every
#: shooting at the file's tolerance accepts a stall this close (`shooting.newton_gd`'s ``floor``)
CROSS_CHECK_ACCEPT = 1e-9


def _other_form(problem, lprob, tr, r, sol_l, opts, say):
    tprob = time_problem(lprob, float(sol_l.final_state[5]))
    tt = MeeTransfer(tprob, opts)
    H0 = float(sol_l.trajectory["hamiltonian"][0]) * (-float(r.z[7]))  # undo the lam0 = -1 rescaling
    lam = np.concatenate([np.asarray(r.z[:5]), [-H0]])
    c = 1.0 / np.linalg.norm(lam)
    z_t = np.concatenate([c * lam, [float(sol_l.final_state[5]) / tt.Tu], [c * float(r.z[7])]])
    rt = tt.shoot(z_t, tt.p(tt.thrust))
    say(f"indirect/mee: time form from the longitude-form extremal: {rt.status}, |r| = {rt.residual_norm:.1e}, "
        f"t_f = {tt.hours(rt.aux):.9f} h")
    # accepted by its residual, not by the name of its stop: a Newton that stalls at |r| = 1.5e-12
    # against a tolerance of 1e-12 has the extremal (the answer is re-flown and verified after)
    if not tt.admissible(rt, accept=CROSS_CHECK_ACCEPT):
        return None
    bp = tt.bp(tt.p(tt.thrust), True)
    return build_solution(tprob, bp, rt, state_scale=tt.D, s_scale=tt.S, control_tol=opts["control_tolerance"],
                          n_max=sample_cap(problem, opts, tr.revolutions(r.z[6])), angle_controls=(0,),
                          message=rt.message,
                          extra={"final_time_hours": tt.hours(rt.aux), "revolutions": tr.revolutions(r.z[6]),
                                 "form": "time (mee_time), from the longitude-form extremal"})


def _failure(problem, tr, message, t_start):
    """No extremal: the flight of the file's guess (up to where it stays valid), marked not
    converged; never invented numbers."""
    from ..solution import Status
    from ..solvers import fly_problem

    sol = fly_problem(problem)
    return sol.with_(status=Status.NOT_CONVERGED, method="indirect", message=message,
                     wall_time=time.perf_counter() - t_start)


