"""The horizon search of the bounds: the smallest feasible horizon of an LP
(:func:`_first_feasible`, which does not assume that feasibility is monotone in the horizon) and,
for the flexible bound, the discretization's horizon doubled while the LP is infeasible over it
(:func:`extend_horizon`).
"""

from __future__ import annotations

__all__ = ["extend_horizon"]


def _first_feasible(problem, limit, start, fine_until, sol=None):
    """Smallest feasible N in [0, problem.max_steps], searched from ``start`` without assuming
    that feasibility is monotone in N over the whole range.

    Upward from ``start`` (downward first if ``start`` is already feasible) in steps of 1/16 of
    N below ``fine_until`` and doubling beyond it (``fine_until=0``: a plain bisection, doubling
    up or straight down to 0 first), to the first feasible N; then bisected within
    that last bracket, where feasibility is assumed monotone and checked at the answer (feasible
    at N, infeasible at N - 1).  A plain bisection from a guess above the answer can miss it (the
    laboratory pitch90 is feasible at 13.26 s and not at its 27.2 s bang-bang time).  ``sol``
    caches the LPs solved (N -> (feasible, u, info)).  Returns (N or None, u, info at N, info at
    N - 1).
    """
    n_max = problem.max_steps
    sol = {} if sol is None else sol

    def solve(n):
        if n not in sol:
            sol[n] = problem.solve(n, limit)
        return sol[n]

    def step(n):
        return max(1, -(-n // 16)) if n < fine_until else max(1, n)

    cand = min(max(0, int(start)), n_max)
    if solve(cand)[0]:
        lo, hi = -1, cand
        while hi > 0:
            c = max(0, hi - step(hi))
            if solve(c)[0]:
                hi = c
            else:
                lo = c
                break
    else:
        lo = cand
        while True:
            if lo >= n_max:
                info = sol[lo][2]
                return None, None, info, info
            c = min(n_max, lo + step(lo))
            if solve(c)[0]:
                hi = c
                break
            lo = c
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if solve(mid)[0]:
            hi = mid
        else:
            lo = mid
    below = solve(hi - 1) if hi >= 1 else (False, None, {"status": 2})
    return hi, sol[hi][1], sol[hi][2], below[2]


def extend_horizon(make_problem, limit, start, fine_until, horizon, max_horizon):
    """:func:`_first_feasible` on ``make_problem(h)`` (an LP discretized over ``h`` s) from
    ``h = horizon``, the horizon doubled while the LP is infeasible over all of it and shorter than
    ``max_horizon``, each search starting where the last ended.  A longer horizon leaves the
    first steps' model as it was, so the LPs solved stay valid (one ``sol`` for all).  Returns
    (N or None, u, info at N, info at N - 1, the last problem).
    """
    h = horizon
    sol = {}
    while True:
        prob = make_problem(h)
        N, u, info_n, info_below = _first_feasible(prob, limit, start, fine_until, sol)
        if N is not None or h >= max_horizon:
            return N, u, info_n, info_below, prob
        start = prob.max_steps
        h = 2.0 * h
