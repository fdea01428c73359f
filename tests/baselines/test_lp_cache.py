"""scole_gym.bounds.lp_cache: the bounds' LPs through a disk cache keyed by every bit of the problem."""

import os

import numpy as np
import pytest
import scipy.optimize as so
import scipy.sparse as sp

from scole_gym.bounds import lp_cache
from scole_gym.envs.library import CACHE_ENV


def _problem():
    rng = np.random.default_rng(3)
    A_eq = rng.normal(size=(3, 8))
    v = rng.uniform(-0.5, 0.5, 8)
    return {"c": np.zeros(8), "A_ub": sp.csr_matrix(np.eye(8)[:2]), "b_ub": np.full(2, 0.9), "A_eq": A_eq, "b_eq": A_eq @ v,
            "bounds": (-1.0, 1.0), "method": "highs"}


@pytest.fixture
def solves(monkeypatch, tmp_path):
    """The cache in ``tmp_path``; the list of the problems scipy was asked to solve."""
    monkeypatch.setenv(CACHE_ENV, str(tmp_path))
    calls, real = [], so.linprog

    def counted(*args, **kwargs):
        calls.append(kwargs.get("method"))
        return real(*args, **kwargs)

    monkeypatch.setattr(so, "linprog", counted)
    return calls


def test_a_hit_is_scipys_solution_bit_for_bit_without_solving(solves, tmp_path):
    p = _problem()
    first = lp_cache.linprog(**p)
    direct = np.asarray(so.linprog(**p).x)  # (scipy itself, not the cache)
    assert first.status == 0 and np.array_equal(first.x, direct)
    assert len(solves) == 2 and len(os.listdir(tmp_path)) == 1
    again = lp_cache.linprog(**p)
    assert len(solves) == 2  # read, not solved
    assert again.status == first.status and again.message == first.message and np.array_equal(again.x, first.x)


def test_any_change_of_the_problem_misses(solves, tmp_path):
    p = _problem()
    lp_cache.linprog(**p)
    base = lp_cache.problem_key(*(p[k] for k in ("c", "A_ub", "b_ub", "A_eq", "b_eq", "bounds", "method")))
    A = p["A_eq"].copy()
    A[1, 2] = np.nextafter(A[1, 2], np.inf)  # one bit of one coefficient
    b_ub = p["b_ub"].copy()
    b_ub[0] = np.nextafter(b_ub[0], 0.0)
    sparse = p["A_ub"].copy()
    sparse.data[0] = np.nextafter(1.0, 2.0)
    changes = [{"A_eq": A}, {"b_ub": b_ub}, {"A_ub": sparse}, {"A_ub": None, "b_ub": None}, {"method": "highs-ipm"},
               {"bounds": [(-1.0, 1.0)] * 8}, {"bounds": [(-1.0, 1.0)] * 7 + [(-1.0, None)]}, {"c": np.ones(8)}]
    keys = {base}
    for change in changes:
        q = {**p, **change}
        keys.add(lp_cache.problem_key(*(q[k] for k in ("c", "A_ub", "b_ub", "A_eq", "b_eq", "bounds", "method"))))
        lp_cache.linprog(**q)
    assert len(keys) == 1 + len(changes) and len(solves) == 1 + len(changes)
    assert len(os.listdir(tmp_path)) == 1 + len(changes)


def test_an_infeasible_lp_is_cached_as_infeasible_and_a_corrupt_file_is_solved_again(solves, tmp_path):
    p = {**_problem(), "b_eq": np.full(3, 50.0)}  # out of reach of |v| <= 1
    out = lp_cache.linprog(**p)
    assert out.status == 2 and out.x is None
    again = lp_cache.linprog(**p)
    assert (again.status, again.x, again.message) == (2, None, out.message) and len(solves) == 1
    q = _problem()
    good = lp_cache.linprog(**q)
    for f in os.listdir(tmp_path):
        with open(tmp_path / f, "wb") as fh:
            fh.write(b"not an npz")
    n = len(solves)
    fixed = lp_cache.linprog(**q)
    assert len(solves) == n + 1 and np.array_equal(fixed.x, good.x)
    assert lp_cache.linprog(**q).status == 0 and len(solves) == n + 1  # rewritten whole, read again


def test_the_cache_can_be_turned_off(monkeypatch, tmp_path):
    monkeypatch.setenv(CACHE_ENV, "off")
    monkeypatch.chdir(tmp_path)
    assert lp_cache.linprog(**_problem()).status == 0 and not list(tmp_path.iterdir())
