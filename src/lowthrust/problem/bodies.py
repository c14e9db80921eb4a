"""Central bodies by name: gravitational parameter, equatorial radius and J2, with their sources.

A problem file names its body (``[constants] body = "earth"``) instead of typing ``mu``; the radius
serves the plausibility checks (a periapsis inside the body) and the plots, and J2 is used only
when the file asks for it (``j2 = true``). Values (SI):

- GM: Earth, WGS 84 / EGM2008 (IERS Conventions 2010); the Sun, the JPL DE405-era value used by
  pykep; the planets (Saturn: its system) and the Moon, JPL DE440 (Park et al. 2021, AJ 161:105, table 7).
- Equatorial radius: Earth, WGS 84; the Sun and the planets, IAU WGCCRE 2015 (Archinal et al.
  2018, Celest. Mech. Dyn. Astr. 130:22; the Sun's nominal radius from IAU 2015 Resolution B3).
- J2 (unnormalised): Earth, EGM2008; Mars, MRO120 (Konopliv et al. 2016); Venus, Konopliv et
  al. 1999; the Moon, GRAIL GL0660B (Konopliv et al. 2013); Jupiter, Juno (Iess et al. 2018);
  the Sun's J2 (2e-7) is left out: negligible for a transfer.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Body:
    name: str  # lower case, as problem files name it
    mu: float  # m^3/s^2
    radius: float  # m, equatorial
    j2: float | None  # unnormalised; None where not tabulated
    ccsds: str  # CCSDS OEM CENTER_NAME
    color: str  # its colour in the plots


#: the one table of bodies (problem files, plausibility checks, plots, OEM export)
BODIES: dict[str, Body] = {b.name: b for b in (
    Body("sun", 1.32712440018e20, 6.957e8, None, "SUN", "gold"),
    Body("mercury", 2.2031868551e13, 2.4405e6, None, "MERCURY", "0.5"),
    Body("venus", 3.24858592e14, 6.0518e6, 4.458e-6, "VENUS", "goldenrod"),
    Body("earth", 3.986004418e14, 6.378137e6, 1.08262668e-3, "EARTH", "tab:blue"),
    Body("moon", 4.902800118e12, 1.7374e6, 2.0330530e-4, "MOON", "0.6"),
    Body("mars", 4.282837362e13, 3.39619e6, 1.9556e-3, "MARS", "tab:red"),
    Body("jupiter", 1.26712764e17, 7.1492e7, 1.4696572e-2, "JUPITER", "tan"),
    Body("saturn", 3.7940585e16, 6.0268e7, None, "SATURN", "khaki"),
)}


def get_body(name: str) -> Body | None:
    return BODIES.get(name.lower())
