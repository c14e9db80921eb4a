"""The `Model` record: one dynamical system, its names, and its equations as JAX functions.

Every model is written once as ``rhs(s, x, u, k) -> dx/ds`` on plain float64 arrays, where ``s`` is
the independent variable (time or true longitude), ``x`` the state in ``state_names`` order, ``u``
the control in ``control_names`` order and ``k`` the constants in ``constant_names`` order.
Jacobians, costate equations and sensitivities are all obtained from ``rhs`` by JAX
differentiation; nothing downstream re-types an equation.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import jax.numpy as jnp


@dataclass(frozen=True)
class Model:
    """A dynamical model.

    Attributes
    ----------
    name : model id used in problem and solution files.
    independent : ``"t"`` or ``"l"``: the name of the independent variable.
    state_names, control_names, constant_names : the order of x, u and k.
    rhs : ``rhs(s, x, u, k)``, the right-hand side dx/ds.
    running_cost : ``L(s, x, u, k)`` of the ``energy`` objective (None if the model has none).
    objectives : objective names the model supports (solution-file names).
    quantities : ``quantities(x, k) -> dict`` of the terminal quantities that targets can name
        (scalars, or a vector for ``orientation``).
    control_lower, control_upper : admissible box of the control (``-inf``/``inf`` where free).
    final_time : ``final_time(s, x, k)``: the elapsed time at (s, x); for time models that is s.
    """

    name: str
    independent: str
    state_names: tuple[str, ...]
    control_names: tuple[str, ...]
    constant_names: tuple[str, ...]
    rhs: Callable
    objectives: tuple[str, ...]
    quantities: Callable
    control_lower: tuple[float, ...]
    control_upper: tuple[float, ...]
    running_cost: Callable | None = None
    final_time: Callable = field(default=lambda s, x, k: s)
    units: str = ""

    @property
    def n_state(self) -> int:
        return len(self.state_names)

    @property
    def n_control(self) -> int:
        return len(self.control_names)

    def augmented_rhs(self, s, y, u, k):
        """dx/ds with the running cost appended as the last component (zero if none)."""
        x = y[:-1]
        dx = self.rhs(s, x, u, k)
        dj = self.running_cost(s, x, u, k) if self.running_cost is not None else jnp.zeros(())
        return jnp.concatenate([dx, jnp.reshape(dj, (1,))])


def quat_mul(a, b):
    """Hamilton product a ∘ b of quaternions stored as (scalar, i, j, k)."""
    a0, a1, a2, a3 = a[0], a[1], a[2], a[3]
    b0, b1, b2, b3 = b[0], b[1], b[2], b[3]
    return jnp.stack([
        a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
        a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
        a0 * b2 + a2 * b0 + a3 * b1 - a1 * b3,
        a0 * b3 + a3 * b0 + a1 * b2 - a2 * b1,
    ])


def quat_conj(q):
    return q * jnp.array([1.0, -1.0, -1.0, -1.0])
