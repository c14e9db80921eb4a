"""Epochs: the calendar instant (UTC) at which a problem's time starts.

A problem file may name it with the optional top-level key ``epoch`` (ISO 8601, UTC), either a
string (``epoch = "2030-01-01T00:00:00Z"``) or a TOML date-time (``epoch = 2030-01-01T00:00:00Z``).
Without it, `DEFAULT_EPOCH` is used: 2000-01-01T12:00:00 UTC, the calendar instant of J2000 read
as UTC (the models are two-body: the epoch only labels the time axis of an exported ephemeris).

Epochs are held as ISO strings with a ``Z`` and whole microseconds (what CCSDS OEM files carry).
"""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

DEFAULT_EPOCH = "2000-01-01T12:00:00Z"


class EpochError(ValueError):
    """An epoch that is not an ISO 8601 UTC date-time; ``str(err)`` says what was found."""


def parse_epoch(value) -> datetime:
    """A timezone-aware UTC ``datetime`` from an ISO 8601 string or a ``datetime``.

    A time without an offset is taken as UTC; an offset other than zero is refused (the epoch is
    UTC by definition, and silently converting would hide a mistake)."""
    if isinstance(value, datetime):
        dt = value
    elif isinstance(value, str):
        text = value.strip()
        try:
            dt = datetime.fromisoformat(text[:-1] + "+00:00" if text.endswith(("Z", "z")) else text)
        except ValueError:
            raise EpochError(f"expected an ISO 8601 UTC date-time such as '2030-01-01T00:00:00Z', got {value!r}") \
                from None
    else:
        raise EpochError(f"expected an ISO 8601 UTC date-time (a string or a TOML date-time), got {value!r}")
    if dt.tzinfo is None:
        return dt.replace(tzinfo=UTC)
    if dt.utcoffset() != timedelta(0):
        raise EpochError(f"expected a UTC time (offset Z or +00:00), got offset {dt.utcoffset()} in {value!s}")
    return dt.astimezone(UTC)


def format_epoch(dt: datetime) -> str:
    """``YYYY-MM-DDTHH:MM:SS.ffffffZ`` (microseconds always shown)."""
    return dt.astimezone(UTC).strftime("%Y-%m-%dT%H:%M:%S.%fZ")


def normalise_epoch(value) -> str:
    """The canonical string of an epoch (`parse_epoch` then `format_epoch`)."""
    return format_epoch(parse_epoch(value))
