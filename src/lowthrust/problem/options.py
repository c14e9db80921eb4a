"""Every ``[solver.*]`` table's options, declared once: name, default, type, bounds, meaning.

The loader checks each table against its schema when the file is read (an unknown key, a wrong
type or a value out of range is one line naming ``solver.NAME.KEY``, exit status 2), and each
method reads its values with `Problem.options` (the file's table over the defaults, keyword
overrides of the Python call over both, checked the same way). ``docs/problem-files.md`` lists
the same options; `describe` prints them.

The ``indirect`` table has options common to every model and options of the model's family
(``planar``, ``mee``, ``quaternion``: `Model.family`).
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Option:
    default: Any
    kind: type  # float, int, bool, str or list
    doc: str
    minimum: float | None = None
    #: the minimum itself is excluded (``> minimum``) rather than allowed (``>= minimum``)
    strict: bool = False
    choices: tuple | None = None
    maximum: float | None = None


class OptionError(ValueError):
    """``(key, message)``: one bad option (the caller adds the file and the section)."""

    def __init__(self, key, message):
        self.key = key
        super().__init__(message)


class Options(Mapping):
    """Checked option values: a read-only mapping that also reads as attributes (``opts.epsilon``)."""

    def __init__(self, values: dict):
        self._v = dict(values)

    def __getitem__(self, key):
        return self._v[key]

    def __iter__(self):
        return iter(self._v)

    def __len__(self):
        return len(self._v)

    def __getattr__(self, name):
        try:
            return self._v[name]
        except KeyError:
            raise AttributeError(name) from None

    def __repr__(self):
        return f"Options({self._v!r})"


def _check(key: str, o: Option, v):
    kind = o.kind
    if kind is float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise OptionError(key, f"expected a number, got {v!r}")
        v = float(v)
        if not math.isfinite(v):
            raise OptionError(key, f"expected a finite number, got {v}")
    elif kind is int:
        if isinstance(v, bool) or not isinstance(v, int):
            raise OptionError(key, f"expected an integer, got {v!r}")
    elif kind is bool:
        if not isinstance(v, bool):
            raise OptionError(key, f"expected true or false, got {v!r}")
    elif kind is str:
        if not isinstance(v, str):
            what = f"one of {', '.join(map(repr, o.choices))}" if o.choices is not None else "a string"
            raise OptionError(key, f"expected {what}, got {v!r}")
    elif kind is list:
        if not isinstance(v, list) or any(isinstance(e, bool) or not isinstance(e, int) for e in v):
            raise OptionError(key, f"expected a list of integers, got {v!r}")
    if o.choices is not None and v not in o.choices:
        raise OptionError(key, f"expected one of {', '.join(map(repr, o.choices))}, got {v!r}")
    if o.minimum is not None and kind in (float, int):
        if v < o.minimum or (o.strict and v == o.minimum):
            raise OptionError(key, f"expected {'>' if o.strict else '>='} {o.minimum:g}, got {v}")
    if o.maximum is not None and kind in (float, int) and v > o.maximum:
        raise OptionError(key, f"expected <= {o.maximum:g}, got {v}")
    return v


def read(schema: dict[str, Option], given: Mapping | None) -> Options:
    """``given`` over the schema's defaults, each value checked; raises `OptionError`."""
    out = {k: o.default for k, o in schema.items()}
    for key, v in (given or {}).items():
        if key not in schema:
            near = difflib.get_close_matches(key, list(schema), n=1)
            hint = f" (did you mean {near[0]!r}?)" if near else ""
            raise OptionError(key, f"unknown option{hint}; known: {', '.join(sorted(schema))}")
        out[key] = _check(key, schema[key], v)
    return Options(out)


def describe(schema: dict[str, Option]) -> str:
    return "\n".join(f"{k} = {o.default!r}: {o.doc}" for k, o in schema.items())


# --------------------------------------------------------------------------------------------
# [solver.mlm]: the modified linearization method (docs/mlm.md)

MLM = {
    "epsilon": Option(1e-6, float, "stop when the LP's predicted change of the (scaled) objective is below this ...",
                      0.0, True),
    "constraint_tolerance": Option(1e-9, float, "... and every terminal residual (scaled as the verifier "
                                   "measures it) is below this", 0.0, True),
    "stationarity_tolerance": Option(1e-3, float, "the same LP with the initial box must predict less than this "
                                     "too, else the box is reset", 0.0, True),
    "max_restarts": Option(10, int, "how many times the box may be reset to its initial size before giving up",
                           0),
    "max_iterations": Option(2000, int, "iteration budget", 1),
    "box": Option(0.3, float, "initial half-width of the box of admissible control variations, in control "
                  "units (the throttle of model mee: the fraction of full thrust)", 0.0, True),
    "box_free": Option(0.1, float, "initial half-width for the free end, as a fraction of the range "
                       "(end - start)", 0.0, True),
    "box_max_factor": Option(10.0, float, "the box never grows beyond this many times its initial size", 0.0, True),
    "box_min_factor": Option(1e-9, float, "give up when every half-width is below this fraction of its initial "
                             "value", 0.0, True),
    "penalty": Option(10.0, float, "weight of the l1 constraint violation in the merit function and in the "
                      "elastic LP", 0.0, True),
    "accept_ratio": Option(0.1, float, "a step is accepted when actual / predicted merit reduction exceeds this",
                           0.0, True),
    "shrink_on_sign_change": Option(0.5, float, "per-variable box factor when a variation changes sign between "
                                    "accepted steps", 0.0, True),
    "grow_at_edge": Option(1.3, float, "per-variable box factor when a variation keeps its sign at the box's edge",
                           0.0, True),
    "grow_ratio": Option(0.25, float, "... provided the step's actual / predicted merit reduction exceeds this",
                         0.0, True),
    "shrink_on_reject": Option(0.3, float, "box factor after a rejected step", 0.0, True),
    "stall_iterations": Option(25, int, "a feasibility stall: when the worst residual, above 1e-4, has not "
                               "fallen by 1 % over this many accepted iterations, the penalty is raised tenfold "
                               "(up to 1e6 times its start); 0: never", 0),
    "warm_start": Option("", str, "a problem file solved first, whose solution starts this one (two-stage "
                         "procedure; relative to this file)"),
    "polish_steps": Option(8, int, "Gauss-Newton feasibility steps at the end, to bring residuals below the "
                           "tolerance", 0),
    "newton_steps": Option(6, int, "Newton steps on the grid problem's KKT conditions after the LP iteration has "
                           "converged (exact Hessian of the Lagrangian on the variables not at a bound), so that "
                           "the reported value is the grid's optimum; 0: none", 0),
    "newton_early": Option(3, int, "attempts of the Newton phase during the LP iteration (a fixed end only), once "
                           "the residuals are below 1e-6 and no control has been at a bound for 3 accepted "
                           "iterations; kept only at a KKT point where the LP with the initial box predicts no "
                           "change (below 1e-9); 0: only after the LP iteration", 0),
    # 600 before: the LP iteration of a smooth problem above it could only stop at the box resets
    # (the power-limited family at T = 4 - 10 on its 0.01 grid: not_stationary), where the Newton
    # phase reaches the grid's KKT point in 2 - 6 steps (2000 variables: 5 s in all; docs/mlm.md)
    "newton_max_variables": Option(2500, int, "the Newton phase runs only up to this many control variables "
                                   "(the dense Hessian costs N (N m)^2 in time, N m (N m) q in memory)", 0),
    "guidance": Option("auto", str, "the start when there is no --init and no [control] guess: 'auto' (model "
                       "mee: the Q-law flight for an orbit target, a constant control for a rendezvous), "
                       "'qlaw' or 'none' (the constant [control] guess)", choices=("auto", "qlaw", "none")),
}

# --------------------------------------------------------------------------------------------
# [solver.qlaw]: Petropoulos' Lyapunov guidance (guidance/qlaw.py)

QLAW = {
    "tolerance": Option(1e-2, float, "stop when every scaled target residual (q - target)/max(1, |target|) is "
                        "below this: near the target", 0.0, True),
    "budget": Option(3.0, float, "give up at start + budget * (end guess - start) of the independent variable "
                     "(the file's [final] guess; model mee without a guess: budget times a time scale from the "
                     "orbits and the thrust, see guidance/qlaw.py)", 0.0, True),
    "w_p": Option(1.0, float, "weight of p in Q", 0.0),
    "w_ex": Option(1.0, float, "weight of ex in Q", 0.0),
    "w_ey": Option(1.0, float, "weight of ey in Q", 0.0),
    "w_ix": Option(1.0, float, "weight of ix in Q", 0.0),
    "w_iy": Option(1.0, float, "weight of iy in Q", 0.0),
    "w_e": Option(1.0, float, "weight of e in Q (a target eccentricity with a free apse line)", 0.0),
    "w_i": Option(1.0, float, "weight of i in Q (a target inclination with a free node)", 0.0),
    "w_a": Option(1.0, float, "weight of a in Q (a target semi-major axis without a target e)", 0.0),
    "w_penalty": Option(0.0, float, "weight of the periapsis penalty P (0: no penalty)", 0.0),
    "rp_min": Option(0.0, float, "smallest periapsis radius [m] of the penalty (needed when w_penalty > 0)", 0.0),
    "k_penalty": Option(100.0, float, "steepness k of P = exp(k (1 - r_p / rp_min))", 0.0, True),
    "sp_m": Option(3.0, float, "S_p = (1 + (|p - p_T| / (m p_T))^n)^(1/r): m", 0.0, True),
    "sp_n": Option(4.0, float, "S_p: n", 0.0, True),
    "sp_r": Option(2.0, float, "S_p: r", 0.0, True),
    "longitude_samples": Option(64, int, "true longitudes of the grid on which d_max is taken", 8),
    "normalisation": Option("auto", str, "orbit on which d_max is taken: 'osculating' (the current elements), "
                            "'target' (the targeted elements at their target values, the others current) or "
                            "'auto' (target when the thrust acceleration exceeds target_normalisation_ratio "
                            "times the gravity at the target p, else osculating)",
                            choices=("auto", "osculating", "target")),
    "target_normalisation_ratio": Option(0.05, float, "the switch of 'auto' normalisation (thrust acceleration / "
                                         "gravity at the target p; GEO: 3 N is 0.009, 60 N 0.18)", 0.0),
    "effectivity": Option(0.0, float, "coast where the law's rate of descent of Q is below this fraction of the "
                          "best rate on the osculating orbit (Petropoulos' absolute effectivity; 0: always "
                          "thrust; model mee only)", 0.0, maximum=1.0),
}

# --------------------------------------------------------------------------------------------
# [solver.indirect]: Pontryagin shooting (indirect/); common options, then each family's

INDIRECT_COMMON = {
    "tolerance": Option(1e-12, float, "shooting stops when the max-norm of the residual is below this", 0.0, True),
    "max_iterations": Option(60, int, "Newton / gradient-descent iterations per shooting solve", 1),
    "integrator": Option("adaptive", str, "'adaptive' (DOP853 in JAX), 'rk8' or 'rk4' (fixed steps)",
                         choices=("adaptive", "rk8", "rk4")),
    "rtol": Option(1e-12, float, "relative tolerance of the adaptive integrator", 0.0, True),
    "atol": Option(1e-12, float, "absolute tolerance of the adaptive integrator (scaled variables)", 0.0, True),
    "max_steps": Option(200_000, int, "step budget of one adaptive flight", 1),
    "steps": Option(4000, int, "step count of a fixed-step flight (integrator = 'rk8' / 'rk4')", 1),
    "transversality": Option("projection", str, "'projection' (multipliers eliminated) or 'multipliers'",
                             choices=("projection", "multipliers")),
    "multistart": Option(16, int, "number of starting points of the vectorised multi-start (0: none)", 0),
    "seed": Option(0, int, "seed of the multi-start's random costates"),
    "control_tolerance": Option(1e-10, float, "cubic interpolation error allowed in the written control samples",
                                0.0, True),
    "max_samples": Option(2 ** 16, int, "upper bound of the number of control samples written (MEE minimum "
                          "time: at least 256 a revolution unless the file sets it)", 2),
}

INDIRECT_FAMILY = {
    "planar": {
        "explore": Option(False, bool, "run the multi-start even when the cold start converged (more extremals)"),
        "start_scale": Option(1.0, float, "standard deviation of the multi-start's random costates (polar_power)",
                              0.0, True),
    },
    "mee": {
        "cold_start_max_revolutions": Option(3.0, float, "cold start (multi-start) only when the end guess is at "
                                             "most this many revolutions; else continuation", 0.0, True),
        "many_revolution_start": Option("guidance", str, "where more revolutions are guessed than "
                                        "cold_start_max_revolutions: 'guidance' (Q-law, the MLM from it, shooting "
                                        "from its costates) or 'continuation' (cold start at an easy thrust, "
                                        "thrust continuation)", choices=("guidance", "continuation")),
        "guidance_control_step": Option(0.24434609527920614, float, "the guidance start's MLM grid [rad of "
                                        "longitude] when the file's step is not in longitude (14 deg)", 0.0, True),
        "continuation_start_acceleration": Option(0.04, float, "initial thrust acceleration [m/s^2] of the thrust "
                                                  "continuation (0.04 = 60 N on 1500 kg)", 0.0, True),
        "continuation_step": Option(0.05, float, "first step of the thrust continuation (fraction of the path)",
                                    0.0, True),
        "continuation_rtol": Option(1e-9, float, "integration tolerance (rtol = atol) along continuations; every "
                                    "point kept is polished at rtol/atol", 0.0, True),
        "continuation_corrector_tolerance": Option(1e-8, float, "residual tolerance of the continuation corrector",
                                                   0.0, True),
        "continuation_end_exponent": Option(0.9, float, "the fixed end along the thrust continuation: l_f - l0 "
                                            "proportional to thrust^-exponent (docs/problem-files.md: what "
                                            "was measured); on a fold it is retried once +0.05", 0.0, True),
        "continuation_max_steps": Option(3000, int, "step budget of one continuation", 1),
        "global_search": Option(True, bool, "trace t_f(l_f) over revolution counts and return the shortest"),
        "search_revolutions": Option(12.0, float, "revolutions of the end search below the continued end (it stops "
                                     "earlier at a fold: too few revolutions for the thrust)", 0.0),
        "search_revolutions_above": Option(1.0, float, "revolutions of the end search above the continued end",
                                           0.0),
        "search_step": Option(0.25, float, "first step of the l_f continuation [rad]", 0.0, True),
        "end_guess_inverse_acceleration": Option(0.1689, float, "a mee_time file's end guess for the longitude "
                                                 "form: l_f = coefficient / a0 + l0 (paper 001's rule)", 0.0, True),
        "smoothing_barrier": Option("log", str, "minimum fuel: the smoothing of the throttle, 'log' "
                                    "(ln(eta (1 - eta)), a smooth law) or 'quadratic' (eta (1 - eta), a clipped law)",
                                    choices=("log", "quadratic")),
        "smoothing_start": Option(1.0, float, "minimum fuel (model mee): the smoothing eps of the logarithmic "
                                  "barrier where the homotopy starts", 0.0, True),
        "time_of_flight_start": Option(1.1, float, "minimum fuel: where the multi-start finds no extremal, the "
                                       "multi-start again at this multiple of the time of flight, continued back "
                                       "to the file's at a smoothing of 1e-2 (1: not)", 1.0),
        "smoothing_end": Option(1e-6, float, "minimum fuel: the smoothing where the homotopy ends, before the "
                                "exact bang-bang solve", 0.0, True, maximum=1e-6),
        "smoothing_step": Option(0.05, float, "minimum fuel: the first step of the homotopy in "
                                 "ln(eps) / ln(eps_end / eps_start)", 0.0, True),
        "structure_samples": Option(4001, int, "minimum fuel: samples of the switching function on which the "
                                    "switching structure is read (and per flight, the control samples written)",
                                    101),
    },
    "quaternion": {
        "homotopy": Option(True, bool, "continue the target orientation from Lambda0 to +-Lambda* (slerp)"),
        "end_signs": Option("both", str, "ends tried by the homotopy: 'both', 'plus' (+Lambda*) or 'minus'",
                            choices=("both", "plus", "minus")),
        "start_scale": Option(1.0, float, "standard deviation of the multi-start's random reduced costates",
                              0.0, True),
        "polish": Option(True, bool, "polish every extremal in the full 8-costate formulation"),
        "scan_points": Option(17, int, "durations of the J(T), H(T) scan (free duration, no price on time)", 2),
        "weight_factor": Option(2.0, float, "growth of the price on time per continuation step (minimum time)",
                                1.0, True),
        "rk4_steps": Option([], list, "RK4 step counts for the RK4-against-adaptive J table (fixed duration)"),
    },
}


AUTO = {
    "indirect": Option(True, bool, "after the direct method, run the indirect method where it supports the problem "
                       "(from the direct method's costates) and keep the better verified answer"),
    "indirect_time_factor": Option(10.0, float, "the indirect stage stops after this many times the direct "
                                   "stage's processor time (the direct answer stands) ...", 0.0, True),
    "indirect_min_seconds": Option(120.0, float, "... but not before this many seconds of processor time", 0.0),
}


def schema(section: str, model) -> dict[str, Option] | None:
    """The options of ``[solver.SECTION]`` for ``model`` (None: no such table)."""
    if section == "auto":
        return AUTO
    if section == "mlm":
        return MLM
    if section == "qlaw":
        return QLAW
    if section == "indirect":
        return {**INDIRECT_COMMON, **INDIRECT_FAMILY.get(model.family, {})}
    return None


SECTIONS = ("auto", "mlm", "indirect", "qlaw")
