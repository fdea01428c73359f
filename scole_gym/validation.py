"""The checks of option values, one form for the whole house: each returns the value (a Python
number) or raises ``ValueError`` naming the option, the bad value and what is allowed,

    [where: ]name=value is not allowed; allowed: what

The env options (:mod:`scole_gym.envs.options`), the evaluator, the hyperparameters and the
sweeps (``agents``), the training options and the scripts check their numbers with these.
``allowed`` replaces the default statement of what is allowed (the range the check derives from
its bounds) where the option has more to say; ``where`` names the file or section it came from.

    from scole_gym.validation import check_int, check_number

    n_modes = check_int("n_modes", n_modes, 1, 40)                # an integer in [1, 40]
    dt = check_number("control_dt", dt, 0, lo_open=True)          # a finite number > 0
"""

from __future__ import annotations

import math
import numbers

__all__ = ["UserError", "check_bool", "check_choice", "check_int", "check_number", "check_positive", "check_whole", "fail", "is_integer",
           "is_number", "parse_number"]


class UserError(Exception):
    """A mistake in what a user gave (options, files, a command line): the one error class of the
    house for it.  Library code raises it; the entry points (``train.py``, ``evaluate.py``,
    ``sweep.py``) turn it into a one-line ``error:`` message and an exit status."""


def fail(name, value, allowed, where=None):
    """Raise the ``ValueError`` of a bad value: ``[where: ]name=value is not allowed; allowed: ...``."""
    prefix = f"{where}: " if where else ""
    raise ValueError(f"{prefix}{name}={value!r} is not allowed; allowed: {allowed}")


def is_number(value):
    """A real number (Python's or numpy's), not a bool."""
    return isinstance(value, numbers.Real) and not _is_bool(value)


def is_integer(value):
    """An integer (Python's or numpy's), not a bool."""
    return isinstance(value, numbers.Integral) and not _is_bool(value)


def _is_bool(value):
    # numpy's bool, without importing numpy: numpy.bool_ (numpy 1), numpy.bool (numpy 2)
    t = type(value)
    return isinstance(value, bool) or (t.__module__ == "numpy" and t.__name__ in ("bool_", "bool"))


def _range(lo, hi, lo_open, hi_open):
    """The words of a range: ``in [lo, hi]``, ``> lo``, ``<= hi`` ... (``""`` for none)."""
    if lo is not None and hi is not None:
        return f"in {'(' if lo_open else '['}{lo}, {hi}{')' if hi_open else ']'}"
    if lo is not None:
        return f"{'>' if lo_open else '>='} {lo}"
    if hi is not None:
        return f"{'<' if hi_open else '<='} {hi}"
    return ""


def _inside(v, lo, hi, lo_open, hi_open):
    return ((lo is None or (v > lo if lo_open else v >= lo))
            and (hi is None or (v < hi if hi_open else v <= hi)))


def _allowed(kind, lo, hi, lo_open=False, hi_open=False):
    return f"{kind} {_range(lo, hi, lo_open, hi_open)}".rstrip()


def check_number(name, value, lo=None, hi=None, *, lo_open=False, hi_open=False, allowed=None, where=None):
    """``value`` as a float: a finite real number (not a bool) within ``lo`` and ``hi`` (each
    included unless ``lo_open`` / ``hi_open``; None: no bound).  Default ``allowed``: "a finite
    number in [lo, hi]" (or "> lo", ...)."""
    if not is_number(value) or not math.isfinite(value) or not _inside(value, lo, hi, lo_open, hi_open):
        fail(name, value, allowed or _allowed("a finite number", lo, hi, lo_open, hi_open), where)
    return float(value)


def check_positive(name, value, *, allowed=None, where=None):
    """``value`` as a float: a finite number > 0."""
    return check_number(name, value, 0, lo_open=True, allowed=allowed, where=where)


def check_int(name, value, lo=None, hi=None, *, allowed=None, where=None):
    """``value`` as an int: an integer (Python's or numpy's, not a bool, not a float) in
    ``[lo, hi]`` (None: no bound).  Default ``allowed``: "an integer in [lo, hi]" (or ">= lo")."""
    if not is_integer(value) or not _inside(value, lo, hi, False, False):
        fail(name, value, allowed or _allowed("an integer", lo, hi), where)
    return int(value)


def check_whole(name, value, lo=None, hi=None, *, allowed=None, where=None):
    """``value`` as an int: a whole number -- an integer or a float equal to one (``5.0``,
    ``1e6``: a count read from a command line or YAML) -- in ``[lo, hi]``.  Default ``allowed``:
    "a whole number >= lo" (or "in [lo, hi]")."""
    ok = is_number(value) and math.isfinite(value) and float(value) == int(value) and _inside(value, lo, hi, False, False)
    if not ok:
        fail(name, value, allowed or _allowed("a whole number", lo, hi), where)
    return int(value)


def check_bool(name, value, *, where=None):
    """``value`` as a bool when it is one (Python's or numpy's); else the error naming it."""
    if not _is_bool(value):
        fail(name, value, "True or False", where)
    return bool(value)


def check_choice(name, value, choices, *, where=None):
    """``value`` when it is one of ``choices``; else the error listing them."""
    if value not in choices:
        fail(name, value, list(choices), where)
    return value


def parse_number(name, value, integer=False, *, where=None):
    """A number of a description file: ``value`` a number or a string of one (YAML reads
    ``1e-4`` without a dot as a string), not a bool, as a float (``integer``: an int, the value a
    whole number).  Else the error: "a number" / "an integer"."""
    kind = "an integer" if integer else "a number"
    try:
        if _is_bool(value):
            raise TypeError
        out = float(value)
    except (TypeError, ValueError, OverflowError):
        fail(name, value, kind, where)
    if integer:
        if not (math.isfinite(out) and out == int(out)):
            fail(name, value, kind, where)
        return int(out)
    return out
