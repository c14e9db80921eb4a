"""Dynamical models, each written once as JAX functions; the registry maps file names to them."""

from .base import ControlMap, Model, quat_conj, quat_mul
from .mee import MEE, MEE_L, MEE_LONGITUDE, MEE_TIME
from .planar import POLAR_POWER, SOLAR_SAIL
from .quaternion import QUATERNION

MODELS: dict[str, Model] = {
    m.name: m for m in (POLAR_POWER, SOLAR_SAIL, MEE_TIME, MEE_LONGITUDE, MEE, QUATERNION, MEE_L)
}
#: the models a problem or solution file may name (the others are lowthrust's own internal forms)
FILE_MODELS = tuple(name for name, m in MODELS.items() if not m.internal)


def get_model(name: str) -> Model:
    """The `Model` registered as ``name`` (a key of `MODELS`: ``"mee"``, ``"polar_power"``, ...);
    raises `KeyError` listing the known names."""
    try:
        return MODELS[name]
    except KeyError:
        raise KeyError(f"unknown model {name!r}; known: {', '.join(MODELS)}") from None


__all__ = ["FILE_MODELS", "MODELS", "ControlMap", "Model", "get_model", "quat_conj", "quat_mul"]
