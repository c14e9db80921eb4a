"""Shared test helpers: paths, the shared/ folder, and reporting of measured errors.

Measured errors are reported three ways so that they show without ``-s``: in the assertion
message, as a junit ``record_property``, and in a "measured errors" section that
``pytest_terminal_summary`` prints at the end of every run.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

import jax  # noqa: E402

import lowthrust  # noqa: E402,F401

# the tests call lowthrust's internals (below its float64 entry points, lowthrust._jax), as a script
# may: float64 for the whole test process, before any array is made
jax.config.update("jax_enable_x64", True)

REPO = Path(__file__).resolve().parents[1]
PROBLEMS_DIR = REPO / "problems"
PROBLEM_FILES = sorted(PROBLEMS_DIR.glob("*.toml"))
# CI clones the repository into some folder with a copy of shared/ beside it.
SHARED = (REPO / ".." / "shared").resolve()
VERIFIER = SHARED / "verify" / "verify_solution.py"

# A minimal valid problem file; tests derive malformed ones from it.
MINIMAL_POWER_TOML = """schema = "lowthrust.problem/1"
name = "test"
model = "polar_power"
source = "test"

[initial]
t = 0.0
v_r = 0.0
v_phi = 1.0
r = 1.0
phi = 0.0

[target]
r = 1.52

[objective]
name = "energy"

[final]
value = 1.0

[control]
step = 0.1
guess = [0.0, 0.0]
"""

_MEASURED: list[tuple[str, str, float, float]] = []


def require_verifier() -> Path:
    """The independent verifier's path, or skip: a user's clone has no shared/ beside it, and only
    these second-opinion checks need it."""
    if not VERIFIER.is_file():
        pytest.skip(f"the shared verifier is absent: expected {VERIFIER} (shared/ beside the repository)")
    return VERIFIER


class _OwnVerifier:
    """Stand-in for the shared verifier where shared/ is absent (a user's clone): lowthrust's own
    DOP853 re-flight, with the same report keys. It shares the model equations with the solvers,
    so it is a weaker check; the warning says the second opinion was not taken."""

    def check(self, d, rtol):
        from lowthrust.solution import solution_from_dict, verify_solution

        rep = verify_solution(solution_from_dict(d), rtol=rtol)
        if not rep.get("ok"):
            raise RuntimeError(rep.get("message"))
        return rep


def shared_verifier():
    """The independent verifier as a module (its ``check(solution_dict, rtol)``); where shared/ is
    absent, lowthrust's own re-flight with a warning (the test's other checks still run)."""
    import importlib.util
    import warnings

    if not VERIFIER.is_file():
        warnings.warn(f"second opinion not taken: the shared verifier is absent ({VERIFIER}); lowthrust's own "
                      "re-flight checks instead", stacklevel=2)
        return _OwnVerifier()
    spec = importlib.util.spec_from_file_location("shared_verify_solution", VERIFIER)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture
def measured(request, record_property):
    """``measured(label, value, tol)`` records a measured error and returns an assertion message."""

    def record(label: str, value: float, tol: float) -> str:
        value = float(value)
        # a user property travels with the test's reports: from pytest-xdist's workers too, so the
        # summary below is gathered where the reports arrive (`pytest_runtest_logreport`)
        record_property(label, f"{value:.3e} (tol {tol:.1e})")
        return f"{label}: measured {value:.3e}, tolerance {tol:.1e}"

    return record


_PROPERTY = re.compile(r"^(\S+) \(tol (\S+)\)$")


def pytest_runtest_logreport(report):
    if report.when != "teardown":  # the last report of a test carries all its properties
        return
    for label, text in report.user_properties:
        m = _PROPERTY.match(text) if isinstance(text, str) else None
        if m:
            _MEASURED.append((report.nodeid, label, float(m[1]), float(m[2])))


def pytest_terminal_summary(terminalreporter):
    """One line per measured quantity: the worst value over its parametrisations."""
    if not _MEASURED:
        return
    worst: dict[tuple[str, str], list] = {}
    for nodeid, label, value, tol in _MEASURED:
        test = nodeid.split("::", 1)[-1].split("[", 1)[0]
        w = worst.setdefault((test, label), [value, tol, 0])
        if value / tol > w[0] / w[1]:
            w[0], w[1] = value, tol
        w[2] += 1
    terminalreporter.section("measured errors (worst over parametrisations)")
    for (test, label), (value, tol, n) in worst.items():
        flag = "ok " if value <= tol else "BAD"
        terminalreporter.write_line(f"{flag} {value:10.3e} <= {tol:8.1e}  {label}  [{test}, {n} case{'s' * (n > 1)}]")


def pytest_addoption(parser):
    parser.addoption("--full", action="store_true", default=False,
                     help="also run the tests marked slow (long reproductions: minutes each)")


#: the files that take longest (minutes: solves at planets' dates, `auto` chains, forces), run
#: first: pytest-xdist hands whole files to its workers in this order (``--dist loadfile``), so no
#: worker is left with a long file at the end while the others idle (the longest first)
LONGEST_FILES = ("test_planet_problems.py", "test_auto.py", "test_forces.py", "test_cli.py", "test_mee_methods.py",
                 "test_sweep.py", "test_docs_site.py")


def pytest_collection_modifyitems(config, items):
    """The longest files first (`LONGEST_FILES`). Tests marked ``slow`` (whole chains over many
    revolutions, minutes each) run with ``--full`` or ``LOWTHRUST_FULL_TESTS=1``; the default run
    (CI's) skips them, saying so."""
    rank = {name: i for i, name in enumerate(LONGEST_FILES)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: the rest keep their order
    if config.getoption("--full") or os.environ.get("LOWTHRUST_FULL_TESTS") == "1":
        return
    skip = pytest.mark.skip(reason="slow: a long reproduction, run with python -m pytest --full")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)


def run_cli(argv):
    """``(exit status, stdout, stderr)`` of ``lowthrust ARGV`` run in this process."""
    import io
    from contextlib import redirect_stderr, redirect_stdout

    from lowthrust.cli import main

    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        rc = main([str(a) for a in argv])
    return rc, out.getvalue(), err.getvalue()
