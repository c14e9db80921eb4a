"""Export a solution to the tools analysts use next: CCSDS OEM (GMAT, STK, Orekit), CSV and
Parquet (pandas, spreadsheets).

``export_solution(sol, "oem" | "csv" | "parquet", path, step=None)`` samples the solution every
``step`` (seconds for the SI models; default `default_step`) with `sample` and writes one file;
``lowthrust export SOLUTION --format ...`` is the same on the command line. The sampled states
are flown from the solution's own stored states (`lowthrust.export.series`), the formats are
described in `lowthrust.export.oem` and `lowthrust.export.table`, and units, central body, frame
and epoch come from `lowthrust.solution.describe`.
"""

from __future__ import annotations

from pathlib import Path

from .._jax import float64
from .oem import ExportError, check_oem, write_oem
from .series import Series, SeriesError, default_step, sample, sample_times
from .table import write_csv, write_parquet

FORMATS = {"oem": ".oem", "csv": ".csv", "parquet": ".parquet"}


@float64
def export_solution(sol, fmt: str, path, step: float | None = None, source: str = "") -> Path:
    """Write ``sol`` (a `Solution`) in format ``fmt`` (a key of `FORMATS`: ``"oem"``, ``"csv"``,
    ``"parquet"``) to ``path``; returns the path. Samples at ``0, step, 2 step, ...`` and the end
    of the flight (`sample_times`; ``step`` in seconds for the SI models, default `default_step`);
    ``source`` (optional) names where the solution came from in the OEM comments and the Parquet
    metadata.

    Raises `ExportError` for what the format cannot hold (an OEM of a dimensionless model) and
    `SeriesError` for a solution that cannot be sampled (no dense trajectory, a step <= 0)."""
    if fmt not in FORMATS:
        raise ExportError(f"unknown format {fmt!r} (expected one of {', '.join(FORMATS)})")
    if step is not None and not step > 0:
        raise ExportError(f"the step must be positive, got {step:g}")
    if fmt == "oem":
        check_oem(sol)  # before sampling: fail fast
    ser = sample(sol, step)
    if fmt == "oem":
        return write_oem(sol, path, series=ser, source=source)
    if fmt == "csv":
        return write_csv(sol, path, series=ser)
    return write_parquet(sol, path, series=ser, source=source)


__all__ = ["FORMATS", "ExportError", "Series", "SeriesError", "check_oem", "default_step", "export_solution",
           "sample", "sample_times", "write_csv", "write_oem", "write_parquet"]
