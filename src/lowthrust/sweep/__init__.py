"""Trade studies: one problem file solved over a grid of parameter values, on Dask.

``lowthrust sweep FILE --vary KEY=VALUES ...``: `spec` parses the keys and values and builds the
cases, `plan` orders them so that each starts from a solved neighbour, `engine` runs them on a
Dask cluster (embedded, or an existing one) and writes each case's folder atomically, `results`
writes the table and the plots. `child` is the solver process each worker keeps.
"""

from .spec import Case, Sweep, SweepError, load_sweep

__all__ = ["Case", "Sweep", "SweepError", "load_sweep"]
