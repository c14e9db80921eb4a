"""The end search of the MEE transfers (``indirect/mee.py``) reports a best that lies at an edge of
its range as not converged: `search_edge` on traced families of t_f(l_f) made up here (the real
search takes minutes; its path has this shape, see ``lowthrust reproduce``'s GEO cases)."""

from __future__ import annotations

import numpy as np

from lowthrust.indirect.mee import search_edge


def _path(ends, hours):
    return [{"end": float(e), "hours": float(h)} for e, h in zip(ends, hours)]


def _minimum(end, hours):
    return {"end": end, "hours": hours, "kind": "minimum", "admissible": True}


ENDS = np.linspace(80.0, 100.0, 81)


def test_an_interior_minimum_is_not_an_edge():
    hours = 282.0 + 0.05 * (ENDS - 90.0) ** 2  # a minimum at 90, higher at both ends
    assert search_edge([_minimum(90.0, 282.0)], _path(ENDS, hours), 80.0, 100.0, 0.25) == ""


def test_a_family_still_falling_at_the_upper_limit_is_an_edge():
    hours = 300.0 - 0.5 * (ENDS - 80.0) + 0.02 * (ENDS - 84.0) ** 2 * (ENDS < 84)  # falls to the upper limit
    minima = [_minimum(84.5, 298.0)]
    msg = search_edge(minima, _path(ENDS, hours), 80.0, 100.0, 0.25)
    assert "upper edge" in msg and "l_f = 100.0000" in msg and "search_revolutions_above" in msg, msg
    assert "best minimum 298.000000 h" in msg
    msg = search_edge([], _path(ENDS, hours), 80.0, 100.0, 0.25)  # no minimum found at all
    assert "upper edge" in msg and "best minimum" not in msg, msg


def test_the_lower_limit_and_a_minimum_within_a_step_of_it():
    hours = 282.0 + 0.05 * (ENDS - 80.1) ** 2  # the minimum sits 0.1 rad above the lower limit
    msg = search_edge([_minimum(80.1, 282.0)], _path(ENDS, hours), 80.0, 100.0, 0.25)
    assert "lower edge" in msg and "search_revolutions" in msg, msg


def test_a_fold_before_the_limit_is_not_an_edge():
    hours = 282.0 + 0.05 * (ENDS - 95.0) ** 2
    folded = _path(ENDS[ENDS >= 85.0], hours[ENDS >= 85.0])  # the family turned back at 85 (a fold)
    assert search_edge([_minimum(95.0, 282.0)], folded, 70.0, 100.0, 0.25) == ""


def test_an_extremal_shorter_than_the_edge_is_no_edge_whatever_its_kind():
    """A family folded just below its free-end optimum (a 0.68-revolution circularisation at 50 N):
    the optimum, classed an inflection beside the fold, is the shortest extremal found, and the
    traced upper edge is far longer: no shorter transfer is suggested beyond the range (against no
    minimum, the edge's 2.81 h was reported as one, and auto kept a direct answer 1.6e-4 above)."""
    ends = np.linspace(4.2842, 10.5671, 60)
    hours = 1.17674 + 0.3 * (ends - 4.2842)  # rising from the fold (far above the lower limit, 1.0)
    optimum = {"end": 4.28396, "hours": 1.176731, "kind": "inflection", "admissible": True}
    assert search_edge([optimum], _path(ends, hours), 1.0, 10.5671, 0.25) == ""
    abnormal = {**optimum, "admissible": False}  # an inadmissible one proves nothing: still an edge
    assert "upper edge" in search_edge([abnormal], _path(ends, hours), 1.0, 10.5671, 0.25)
    falling = 3.0 - 0.3 * (ends - 4.2842)  # but a family falling below it at the limit still is one
    assert "upper edge" in search_edge([optimum], _path(ends, falling), 1.0, 10.5671, 0.25)


def test_search_plot_counts_revolutions_from_the_initial_longitude_in_both_forms():
    """The traced family and its stationary points share one axis, (l_f - l_0) / 2 pi, whether the
    answer's independent variable is the longitude (start = l_0) or the time (l_0 a state): a
    time-form answer once used its start time (0), shifting the family by l_0 / 2 pi."""
    import math
    from types import SimpleNamespace

    from lowthrust.indirect.search_plot import add_global_search
    from lowthrust.plotting.canvas import subplots

    l0, end = math.pi, math.pi + 2 * math.pi * 3.25
    gs = {"path": [{"end": end, "hours": 10.0}],
          "stationary": [{"revolutions": 3.25, "final_time_hours": 10.0, "kind": "minimum"}]}
    longitude = SimpleNamespace(extra={"global_search": gs}, independent={"name": "l", "start": l0, "end": end},
                                state_names=["p", "ex", "ey", "ix", "iy", "t"], initial_state=[1, 0, 0, 0, 0, 0.0],
                                final_state=[1, 0, 0, 0, 0, 10.0])
    time = SimpleNamespace(extra={"global_search": gs}, independent={"name": "t", "start": 0.0, "end": 10.0},
                           state_names=["p", "ex", "ey", "ix", "iy", "l", "m"], initial_state=[1, 0, 0, 0, 0, l0, 1.0],
                           final_state=[1, 0, 0, 0, 0, end, 0.9])
    for sol in (longitude, time):
        fig, ax = subplots()
        add_global_search(ax, sol)
        line, marker = ax.get_lines()[:2]
        assert abs(line.get_xdata()[0] - marker.get_xdata()[0]) < 1e-12
