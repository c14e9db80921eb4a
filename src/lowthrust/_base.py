"""Names and exceptions that the command line and the problem-file loader need before anything
heavy is imported (no JAX, no NumPy): the methods a file may name, the integration schemes, and
the exceptions that become one line on stderr. The modules that own them re-export them
(`lowthrust.problem.ProblemError`, `lowthrust.flight.NotFlyable`, ...)."""

from __future__ import annotations

#: every method a file or the command line can name (the solvers register under these names);
#: ``auto`` (the default) runs the direct method, then the indirect one where it applies, and
#: answers with the better verified result (`lowthrust.pipeline.auto`)
METHODS = ("auto", "mlm", "indirect", "qlaw", "fly")
#: the fixed-step schemes a file may name, in the order of `lowthrust.integrate.TABLEAUS`
SCHEMES = ("rk4", "rk8")


class ProblemError(ValueError):
    """Bad input in a problem file: ``str(err)`` is one line naming file, key and the fault."""

    def __init__(self, path, key, message):
        self.path, self.key = str(path), key
        # one line whatever the input: a quoted TOML key or a value may hold line breaks
        super().__init__(" ".join(f"{path}: {key}: {message}".splitlines()))


class NoEndGuess(ValueError):
    """A free end with no guess in the file and no method to supply one."""


class NotFlyable(RuntimeError):
    """A control that cannot be flown to the end (the state becomes non-finite on the way, e.g. an
    MEE orbit escaping with ``xi = 1 + ex cos l + ey sin l`` reaching zero)."""


class NoAnswer(RuntimeError):
    """Every stage of a chain failed before it had anything to write (``auto``: the direct and the
    indirect stage both raised): the message says what each stage met; exit status 1."""


class StageBudgetSpent(Exception):
    """Raised from a stage's own progress callback once its time budget is spent (``auto``'s
    indirect stage beside a verified direct answer, `lowthrust.pipeline.auto.budgeted`): the stage
    stops where it next reports progress (every iteration, continuation step and shooting), and
    the earlier candidates stand."""


def without_budget(say):
    """``say`` that no time budget interrupts (its ``without_budget``, where it has one): for a
    chain's finish once its path has converged, so that a found extremal is made into the answer
    (measured: Earth -> Mars leaving 2033-03-01, 500 d at 1 N, the bang-bang solve converged past
    the 120-s budget and was dropped, where it was 0.04 % better than the direct answer)."""
    return getattr(say, "without_budget", say)
