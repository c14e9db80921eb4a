r"""Paper 000's orbit reorientation by the maximum principle, on the generic machinery of `pmp.py`.

Problem (dimensionless, section 3; model `models/quaternion.py`, eq. 3.1 in the ``1/e`` form):
state ``x = (r, v1, c, phi, Lambda)``, control ``p``, ``|p| <= 1``, targets ``c(T) = c0``,
``e(T) = e0``, ``Lambda(T) ∥ Lambda*`` with ``r, v1, phi`` free. Objectives: energy
``J = ∫|p|^2 dt`` with a fixed duration, ``J + w T`` with a free one, minimum time.

Hamiltonian and costates
    ``H = lam0 |p|^2 + lam · f(x, p)`` (eq. 2.2 with its misprint fixed, in the dimensionless form
    of section 3), written once in `pmp.hamiltonian`; ``lam' = -∂H/∂x`` by JAX (`pmp.extremal_rhs`).
    The paper's names: ``lam = (rho, s1, e, chi, M)``; ``N = conj(Lambda) ∘ M``.

Control law (2.4), dimensionless
    ``f`` is affine in ``p``, so ``lam · f(x, p) = lam · f(x, 0) + n · p`` with the switching
    vector ``n = ∂(lam · f)/∂p`` (`switching_vector`, by AD; in the gauge below it is
    ``Nb (s1, e r, (N1 cos phi + N2 sin phi) r / (2 c))``: eq. 2.4 with the ``Nb`` of section 3).
    Energy (``lam0 = -1``): ``p = n / 2`` while ``|n| <= 2``, else ``p = n / |n|`` (saturated).
    Minimum time (``H = lam0 + lam · f``): ``p = n / |n|``.

The state is redundant (8 numbers for a 6-dimensional motion): (3.1) keeps ``|Lambda|`` and the
conic relation ``psi(x) = (c^2/r - 1) sin phi - c v1 cos phi = 0`` (``phi`` is the true anomaly
of the osculating orbit) for every control. This gives the costates two gauge freedoms:

* ``N0 = Lambda · M`` is conserved and does not enter ``H``; we set ``N0 = 0``.
* ``kappa = chi - N3/2`` obeys ``kappa' = -kappa ∂X/∂phi`` (``X`` the thrust part of ``phi'``),
  so ``kappa = 0`` is preserved: the paper's partial solution (2.1). Shifting ``lam`` along the
  transported ``∇psi`` changes ``kappa`` but neither the control nor the trajectory.

Two formulations of the same boundary-value problem, both built on `pmp.BoundaryProblem`:

``"paper"`` (reduced, the robust one): unknowns ``y = (rho, s1, e, N1, N2, N3)`` at ``t = 0``
    (`embed_costates`: ``chi = N3/2``, ``M = Lambda0 ∘ (0, N1, N2, N3) / |Lambda0|^2``), terminal
    constraints ``g = (targets, |Lambda|^2 - |Lambda0|^2, psi - psi0)``. The generic projection
    transversality ``N^T (lam(T) - G^T nu) = 0`` is then one equation: ``null(G)`` is the coasting
    direction ``f(x, p = 0)`` (coasting keeps c, e, Lambda and the invariants), i.e.
    ``lam(T) · f(x(T), 0) = 0``. The two invariant rows vanish along every flight; they are
    dropped from the Newton system and reported. Not the paper's (2.5), which is wrong.
``"full"`` (exact for the 8-dimensional problem as posed): unknowns ``lam(0)`` (8), terminal
    constraints the targets only, ``lam(T) = G^T nu`` (three equations: ``chi(T) = 0``, the
    ``(rho, s1)`` combination along ``∇e``, ``Lambda · M = 0``). Its Newton basin is small; every
    extremal found in the paper gauge is polished here. The file's initial state is off the conic
    by ``psi0 ≈ 5e-9`` (rounded data), so the two differ at that level; both J are reported.

Consequence of the correct transversality: ``H(T) = -|p|^2 + n · p = |p(T)|^2`` (or ``|n| - 1``
saturated) ``>= 0`` and ``dJ/dT = -H(T)``: the paper's free-duration problem (``H(T) = 0``) has no
solution unless ``p(T) = 0``. `quaternion_scan` scans ``J(T)``, ``H(T)`` instead.

Continuation and multi-start: a homotopy of the target orientation from ``Lambda0`` to ``+Lambda*``
and to ``-Lambda*`` (the same orientation, reached by different families), a vectorised multi-start
(`shooting.batched_newton`) from random costates, every extremal kept, deduplicated and ranked by J.
Minimum time is reached from an energy extremal by continuation in the price ``w`` of ``J + w T``:
once ``|n| >= 2`` all along, the weighted extremal is the minimum-time one (``lam0 = -(1 + w)``).
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np

from ..flight import target_residuals
from ..models import quat_conj, quat_mul
from ..problem import Problem
from .continuation import pseudo_arclength
from .options import make_integrator
from .pmp import BoundaryProblem, hamiltonian
from .shooting import ShootingResult, batched_newton, newton_gd

ENERGY, WEIGHTED, TIME = "energy", "weighted", "time"
POLISH_ACCEPT = 1e-10  # a polished extremal whose Newton stalls below this residual is kept (issue 4's bar)


# --------------------------------------------------------------------------------------------
# Control laws (2.4), derived from H


def switching_vector(model, k=None):
    """``n(s, x, lam[, k]) = ∂(lam · f)/∂p``; exact for any ``p`` since f is affine in p. The
    ``k`` passed at call time wins over the one given here."""
    def n(s, x, lam, k_=None):
        kk = k if k_ is None else k_
        return jax.grad(lambda p: jnp.dot(lam, model.rhs(s, x, p, kk)))(jnp.zeros(model.n_control))

    return n


def _safe_norm(v):
    return jnp.sqrt(jnp.dot(v, v) + 1e-300)


def energy_law(model, k=None, bound=1.0):
    """``argmax_{|p| <= bound} (-|p|^2 + lam · f)``: ``n/2`` inside the ball, ``bound n/|n|`` outside."""
    n_of = switching_vector(model, k)

    def law(s, x, lam, k_=None):
        n = n_of(s, x, lam, k_)
        return n / jnp.maximum(2.0, _safe_norm(n) / bound)

    return law


def time_law(model, k=None, bound=1.0):
    """``argmax_{|p| <= bound} lam · f = bound n / |n|`` (minimum time; independent of lam0)."""
    n_of = switching_vector(model, k)

    def law(s, x, lam, k_=None):
        n = n_of(s, x, lam, k_)
        return bound * n / _safe_norm(n)

    return law


# --------------------------------------------------------------------------------------------
# Invariants and the gauge of the costates


def conic_invariant(x):
    """``psi = (c^2/r - 1) sin phi - c v1 cos phi``: zero when phi is the osculating true anomaly."""
    r, v1, c, phi = x[0], x[1], x[2], x[3]
    return (c * c / r - 1.0) * jnp.sin(phi) - c * v1 * jnp.cos(phi)


def invariants(x):
    """The two quantities (3.1) keeps for every control: ``|Lambda|^2`` and ``psi``."""
    return jnp.stack([jnp.dot(x[4:8], x[4:8]), conic_invariant(x)])


def embed_costates(lam_quat0, y):
    """``lam(0)`` (8) from the reduced costates ``y = (rho, s1, e, N1, N2, N3)``: ``chi = N3/2``
    (eq. 2.1) and ``M = Lambda0 ∘ (0, N1, N2, N3) / |Lambda0|^2`` (so ``N0 = 0``)."""
    nq = jnp.concatenate([jnp.zeros(1), y[3:6]])
    m = quat_mul(lam_quat0, nq) / jnp.dot(lam_quat0, lam_quat0)
    return jnp.concatenate([y[:3], y[5:6] / 2.0, m])


def reduce_costates(lam_quat0, lam):
    """Inverse of `embed_costates` on its image; returns ``(y, N0, kappa)`` with ``kappa = chi - N3/2``."""
    nq = quat_mul(quat_conj(lam_quat0), lam[4:8])
    y = jnp.concatenate([lam[:3], nq[1:4]])
    return y, nq[0], lam[3] - nq[3] / 2.0


def slerp(a, b, s):
    """Unit quaternion on the great arc from ``a`` to ``b`` (both normalised) at fraction ``s``."""
    a = a / jnp.linalg.norm(a)
    b = b / jnp.linalg.norm(b)
    om = jnp.arccos(jnp.clip(jnp.dot(a, b), -1.0, 1.0))
    so = jnp.sin(om)
    return jnp.where(so > 1e-12, (jnp.sin((1 - s) * om) * a + jnp.sin(s * om) * b) / jnp.where(so > 1e-12, so, 1.0),
                     a + s * (b - a))


# --------------------------------------------------------------------------------------------
# The boundary-value problems


@dataclasses.dataclass(frozen=True)
class Params:
    """What continuation varies: the target quaternion, the end (fixed, or the free end's guess)
    and the price on time ``w`` (kind "weighted")."""

    target: np.ndarray
    end: float
    w: float = 0.0

    def tree(self):
        return jnp.asarray(self.target, float), jnp.asarray(self.end, float), jnp.asarray(self.w, float)


class Reorientation:
    """The BVPs of one quaternion problem file, in both formulations, as jitted functions of
    ``(z, target, end, w)``. ``kind``: "energy" (fixed end), "weighted" (``J + w T``, free end) or
    "time" (minimum time, free end, normalised costates)."""

    def __init__(self, problem: Problem, opts: dict, kind: str):
        if kind not in (ENERGY, WEIGHTED, TIME):
            raise ValueError(f"kind: expected energy, weighted or time, got {kind!r}")
        self.problem, self.opts, self.kind = problem, opts, kind
        self.model = problem.model
        self.k = jnp.asarray(problem.k)
        self.x0 = jnp.asarray(problem.x0)
        self.quat0 = self.x0[4:8]
        self.inv0 = invariants(self.x0)
        self.integrator = make_integrator(opts)
        self.m_targets = int(target_residuals(problem, self.x0, self.k).shape[0])
        self.free_end = kind != ENERGY
        self.normalise = kind == TIME
        self.law = time_law(self.model, self.k) if kind == TIME else energy_law(self.model, self.k)

    # -- construction of the generic problems (callable inside a trace: params may be tracers)
    def _targets_problem(self, target):
        conditions = tuple(dataclasses.replace(c, value=target) if c.quantity == "orientation"
                           else c for c in self.problem.conditions)
        return dataclasses.replace(self.problem, conditions=conditions)

    def boundary_problem(self, target, end, w, formulation="paper") -> BoundaryProblem:
        prob = self._targets_problem(target)
        k = self.k
        if formulation == "paper":
            def terminal(s, x):
                return jnp.concatenate([target_residuals(prob, x, k), invariants(x) - self.inv0])
            m = self.m_targets + 2
        elif formulation == "full":
            def terminal(s, x):
                return target_residuals(prob, x, k)
            m = self.m_targets
        else:
            raise ValueError(f"formulation: expected 'paper' or 'full', got {formulation!r}")
        phi = None
        if self.kind == WEIGHTED:
            def phi(s, x):
                return w * s
        elif self.kind == TIME:
            def phi(s, x):
                return s
        return BoundaryProblem(model=self.model, k=k, s0=float(self.problem.s0), x0=self.x0,
                               control_law=self.law, terminal=terminal, m=m, end=end,
                               free_end=self.free_end, phi=phi, running_cost=self.kind != TIME,
                               normalise=self.normalise, transversality="projection",
                               integrator=self.integrator)

    @property
    def n_reduced(self):
        return 6 + int(self.free_end) + int(self.normalise)

    def embed(self, zr):
        """Reduced unknowns ``(y, [T], [lam0])`` -> the paper-formulation BoundaryProblem's ``z``."""
        return jnp.concatenate([embed_costates(self.quat0, zr[:6]), zr[6:]])

    def reduce(self, z):
        y, _, _ = reduce_costates(self.quat0, z[:8])
        return jnp.concatenate([y, z[8:]])

    def _keep(self, size):
        drop = {self.m_targets, self.m_targets + 1}
        return np.array([i for i in range(size) if i not in drop])

    @functools.cached_property
    def residual_paper(self):
        """jit ``(zr, target, end, w) -> (r, aux)``; aux adds the invariant rows ("invariants")."""
        def f(zr, target, end, w):
            bp = self.boundary_problem(target, end, w, "paper")
            r, aux = bp.residual_aux(self.embed(zr))
            keep = self._keep(r.shape[0])
            aux = dict(aux, invariants=r[self.m_targets:self.m_targets + 2])
            return r[keep], aux

        return jax.jit(f)

    @functools.cached_property
    def rj_paper(self):
        def fun(zr, target, end, w):
            r, aux = self.residual_paper.__wrapped__(zr, target, end, w)
            return r, (r, aux)

        jac = jax.jacfwd(fun, has_aux=True)

        def rj(zr, target, end, w):
            J, (r, aux) = jac(zr, target, end, w)
            return r, J, aux

        return jax.jit(rj)

    @functools.cached_property
    def residual_full(self):
        def f(z, target, end, w):
            return self.boundary_problem(target, end, w, "full").residual_aux(z)

        return jax.jit(f)

    @functools.cached_property
    def rj_full(self):
        def fun(z, target, end, w):
            r, aux = self.residual_full.__wrapped__(z, target, end, w)
            return r, (r, aux)

        jac = jax.jacfwd(fun, has_aux=True)

        def rj(z, target, end, w):
            J, (r, aux) = jac(z, target, end, w)
            return r, J, aux

        return jax.jit(rj)

    @functools.cached_property
    def rjp_homotopy(self):
        """jit ``(z, s, end_q, end, w) -> (r, ∂r/∂z, ∂r/∂s, aux)``, target ``slerp(Lambda0, end_q, s)``."""
        def F(z, s, end_q, end, w):
            r, aux = self.residual_paper.__wrapped__(z, slerp(self.quat0, end_q, s), end, w)
            return r, aux

        jz = jax.jacfwd(lambda z, s, q, e, w: F(z, s, q, e, w)[0], argnums=0)
        js = jax.jacfwd(lambda z, s, q, e, w: F(z, s, q, e, w)[0], argnums=1)

        def rjp(z, s, end_q, end, w):
            r, aux = F(z, s, end_q, end, w)
            return r, jz(z, s, end_q, end, w), js(z, s, end_q, end, w), aux

        return jax.jit(rjp)

    def homotopy(self, end_q, params: Params, z0=None, progress=None, label="homotopy", max_norm=1e3,
                 max_steps=150):
        """Extremal for the target ``end_q`` (a sign of Lambda*) by pseudo-arclength continuation
        (`continuation.pseudo_arclength`) of the target orientation ``slerp(Lambda0, end_q, s)`` from
        ``s = 0``, where zero costates solve the problem (no turn: coasting keeps c, e, Lambda).
        Gives up when the costates exceed ``max_norm`` (the target is out of reach along this
        branch). Returns ``(ShootingResult or None, message)``."""
        p = params.tree()
        eq = jnp.asarray(end_q, float)

        def rjp(z, s):
            return self.rjp_homotopy(jnp.asarray(z), jnp.asarray(s, float), eq, p[1], p[2])

        def diverged(z, s, aux):
            if np.max(np.abs(z)) > max_norm:
                return f"{label}: costates above {max_norm:g} at s = {s:.5f} (target out of reach along this branch?)"
            return None

        z0 = np.zeros(self.n_reduced) if z0 is None else np.asarray(z0, float)
        res = pseudo_arclength(rjp, z0, 0.0, 1.0, step=0.1, max_step=1.0, max_steps=max_steps, tol=1e-11,
                               stop=diverged, progress=progress, label=label)
        if not res.reached:
            if progress:
                progress(f"  {res.message}")
            return None, res.message
        msg = res.message + (f"; {len(res.folds)} fold(s) passed" if res.folds else "")
        return self.newton(res.z, dataclasses.replace(params, target=np.asarray(end_q))), msg

    @functools.cached_property
    def rjp_price(self):
        """jit ``(z, log_w, target, end) -> (r, ∂r/∂z, ∂r/∂log_w, aux)`` (continuation in the price)."""
        def F(z, lw, target, end):
            return self.residual_paper.__wrapped__(z, target, end, jnp.exp(lw))

        jz = jax.jacfwd(lambda z, lw, q, e: F(z, lw, q, e)[0], argnums=0)
        jw = jax.jacfwd(lambda z, lw, q, e: F(z, lw, q, e)[0], argnums=1)

        def rjp(z, lw, target, end):
            r, aux = F(z, lw, target, end)
            return r, jz(z, lw, target, end), jw(z, lw, target, end), aux

        return jax.jit(rjp)

    @functools.cached_property
    def rjp_end(self):
        """jit ``(z, end, target, w) -> (r, ∂r/∂z, ∂r/∂end, aux)`` (continuation in the duration)."""
        def F(z, end, target, w):
            return self.residual_paper.__wrapped__(z, target, end, w)

        jz = jax.jacfwd(lambda z, e, q, w: F(z, e, q, w)[0], argnums=0)
        je = jax.jacfwd(lambda z, e, q, w: F(z, e, q, w)[0], argnums=1)

        def rjp(z, end, target, w):
            r, aux = F(z, end, target, w)
            return r, jz(z, end, target, w), je(z, end, target, w), aux

        return jax.jit(rjp)

    # -- solving
    def newton(self, z0, params: Params, formulation="paper", tol=None, max_iter=None, max_step=None):
        p = params.tree()
        rj = self.rj_paper if formulation == "paper" else self.rj_full
        res = self.residual_paper if formulation == "paper" else self.residual_full
        return newton_gd(lambda z: rj(jnp.asarray(z), *p), np.asarray(z0, float),
                         residual=lambda z: res(jnp.asarray(z), *p),
                         tol=self.opts["tolerance"] if tol is None else tol,
                         max_iter=self.opts["max_iterations"] if max_iter is None else max_iter, max_step=max_step)

    def full_from_paper(self, zr, params: Params):
        """Start of the full formulation from a paper-gauge solution (same lam(0), T, lam0)."""
        return np.asarray(self.embed(jnp.asarray(zr)))

    def objective(self, aux):
        return float(aux["objective"])

    def end_of(self, z, params: Params):
        return float(z[6]) if self.free_end else float(params.end)


def target_sign(xf, target):
    """+1 when ``Lambda(T)`` ends at ``+Lambda*``, -1 at ``-Lambda*``."""
    return 1 if float(np.dot(np.asarray(xf)[4:8], np.asarray(target))) >= 0 else -1


# --------------------------------------------------------------------------------------------
# Extremals


@dataclasses.dataclass
class Extremal:
    """One extremal: the reduced (paper-gauge) and full unknowns, their shooting results."""

    kind: str
    params: Params
    paper: ShootingResult
    full: ShootingResult | None = None
    origin: str = ""
    also: list = dataclasses.field(default_factory=list)  # origins of the duplicates found

    @property
    def found_by(self) -> str:
        return self.origin + (f" (and {len(self.also)} other start(s))" if self.also else "")

    @property
    def result(self) -> ShootingResult:
        return self.full if self.full is not None and self.full.converged else self.paper

    @property
    def formulation(self):
        return "full" if self.full is not None and self.full.converged else "paper"

    @property
    def J(self) -> float:
        return float(self.result.aux["objective"])

    @property
    def xf(self):
        return np.asarray(self.result.aux["zf"])[:8]

    @property
    def end(self) -> float:
        return float(self.result.aux["s_f"])


def _distinct(a: Extremal, b: Extremal) -> bool:
    za, zb = np.asarray(a.paper.z), np.asarray(b.paper.z)
    dz = np.max(np.abs(za - zb)) / max(1.0, np.max(np.abs(za)))
    return dz > 1e-6 and abs(a.J - b.J) > 1e-9 * max(1.0, abs(a.J)) or dz > 1e-4


def dedupe_and_rank(extremals):
    """Distinct extremals by increasing J; a duplicate adds its origin to the one kept."""
    out = []
    for e in sorted(extremals, key=lambda e: e.J):
        same = [f for f in out if not _distinct(e, f)]
        if not same:
            out.append(e)
        else:
            same[0].also.append(e.origin)
    return out


def _target(problem):
    t = np.asarray(problem.targets["orientation"], float)
    return t / np.linalg.norm(t)


def find_energy_extremals(bvp: Reorientation, params: Params, progress=print, init_z=None):
    """Fixed-duration energy extremals: from ``init_z`` (reduced unknowns), the homotopies to +-Lambda*,
    and the vectorised multi-start; deduplicated and ranked by J (paper gauge, not yet polished)."""
    opts = bvp.opts
    found: list[Extremal] = []
    target = np.asarray(params.target)
    if init_z is not None:
        r = bvp.newton(init_z, params)
        if r.converged:  # the user's start converged: no search beyond it
            progress(f"indirect: converged from the given costates (|r| = {r.residual_norm:.1e})")
            return [Extremal(bvp.kind, params, r, origin="given start")]
        progress(f"indirect: the given costates did not converge ({r.message}); searching")
    signs = {"both": (1, -1), "plus": (1,), "minus": (-1,)}[opts["end_signs"]]
    if opts["homotopy"]:
        for sign in signs:
            name = f"{'+' if sign > 0 else '-'}Lambda*"
            progress(f"indirect: homotopy of the target orientation Lambda0 -> {name} (pseudo-arclength)")
            res, _ = bvp.homotopy(sign * target, params, progress=progress, label=name)
            if res is not None and res.converged:
                found.append(Extremal(bvp.kind, params, res, origin=f"homotopy to {name}"))
    count = opts["multistart"]
    if count > 0:
        rng = np.random.default_rng(opts["seed"])
        Z0 = np.concatenate([np.zeros((1, 6)), opts["start_scale"] * rng.standard_normal((count - 1, 6))])
        p = params.tree()
        progress(f"indirect: vectorised multi-start from {len(Z0)} points")
        Z, rn = batched_newton(lambda z: bvp.residual_paper(z, *p)[0], Z0, iterations=40, tol=1e-11)
        for i in np.argsort(rn):
            if not np.isfinite(rn[i]) or rn[i] > 1e-6:
                continue
            r = bvp.newton(Z[i], params, max_iter=20)
            if r.converged:
                found.append(Extremal(bvp.kind, params, r, origin=f"multi-start {i}"))
        progress(f"  multi-start: {int(np.sum(rn <= 1e-6))} of {len(Z0)} starts reached |r| <= 1e-6")
    return dedupe_and_rank(found)


def polish(bvp: Reorientation, ext: Extremal, progress=None) -> Extremal:
    """The extremal in the full 8-costate formulation, started from the paper-gauge costates."""
    z0 = bvp.full_from_paper(ext.paper.z, ext.params)
    r = bvp.newton(z0, ext.params, formulation="full")
    if not r.converged and r.residual_norm <= POLISH_ACCEPT:
        # Newton stops improving at the round-off floor of the flight (|lam| ~ 10..20): accept it
        r = dataclasses.replace(r, status="converged", message=r.message + f"; accepted: below {POLISH_ACCEPT:g} "
                                "(the round-off floor of the flight; the tolerance was not reached)")
    ext.full = r
    if progress:
        progress(f"  polish (full formulation): {r.status}, |r| = {r.residual_norm:.1e}, J = "
                 f"{float(r.aux['objective']):.12g} (paper gauge {float(ext.paper.aux['objective']):.12g})")
    return ext


# --------------------------------------------------------------------------------------------
# Along an extremal


def along(bvp: Reorientation, ext: Extremal, nodes):
    """States, costates, controls, H, |n| at ``nodes`` on the extremal (its best formulation)."""
    form = ext.formulation
    p = ext.params
    bp = bvp.boundary_problem(jnp.asarray(p.target), p.end, p.w, form)
    z = jnp.asarray(ext.result.z) if form == "full" else bvp.embed(jnp.asarray(ext.paper.z))
    lam, s_f, lam0, _ = bp.split(z)
    F = bp.flow(lam0)
    zs, status = bvp.integrator.nodes(F, bp.initial(lam), jnp.asarray(nodes))
    xs, ls = zs[:, :8], zs[:, 8:16]
    us = jax.vmap(lambda s, x, lm: bvp.law(s, x, lm, bvp.k))(jnp.asarray(nodes), xs, ls)
    L = None if bvp.kind == TIME else bvp.model.running_cost
    H = jax.vmap(hamiltonian(bvp.model, bvp.k, lam0, L))(jnp.asarray(nodes), xs, ls, us)
    n_of = switching_vector(bvp.model, bvp.k)
    ns = jax.vmap(lambda s, x, lm: n_of(s, x, lm))(jnp.asarray(nodes), xs, ls)
    return {"t": np.asarray(nodes), "x": np.asarray(xs), "lam": np.asarray(ls), "p": np.asarray(us),
            "H": np.asarray(H), "n": np.asarray(ns), "J": np.asarray(zs[:, 16]), "status": int(status),
            "lam0": float(lam0)}


def end_hamiltonian(bvp: Reorientation, ext: Extremal) -> float:
    """H at the end of an extremal, from the final point of its own flight."""
    zf = np.asarray(ext.result.aux["zf"])
    xf, lf = jnp.asarray(zf[:8]), jnp.asarray(zf[8:16])
    lam0 = -1.0
    if bvp.kind == TIME:
        lam0 = float(ext.result.z[-1])
    u = bvp.law(0.0, xf, lf, bvp.k)
    L = None if bvp.kind == TIME else bvp.model.running_cost
    return float(hamiltonian(bvp.model, bvp.k, lam0, L)(ext.end, xf, lf, u))


def profile(bvp: Reorientation, ext: Extremal, n=4001) -> dict:
    """Dense samples along an extremal with c, e, |p| and the quaternion components."""
    nodes = np.linspace(float(bvp.problem.s0), ext.end, n)
    a = along(bvp, ext, nodes)
    x = a["x"]
    e = np.sqrt(np.maximum(0.0, 1 + x[:, 2] ** 2 * (x[:, 1] ** 2 + x[:, 2] ** 2 / x[:, 0] ** 2 - 2 / x[:, 0])))
    a.update(c=x[:, 2], e=e, pnorm=np.linalg.norm(a["p"], axis=1), L=x[:, 4:8])
    return a


def supports(problem: Problem) -> bool:
    return problem.model.name == "quaternion" and "orientation" in problem.targets


__all__ = ["Extremal", "Params", "Reorientation", "along", "conic_invariant", "dedupe_and_rank", "embed_costates",
           "end_hamiltonian", "energy_law", "find_energy_extremals", "invariants", "polish", "profile",
           "reduce_costates", "slerp", "supports", "switching_vector", "target_sign", "time_law"]
