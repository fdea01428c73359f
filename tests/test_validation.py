"""scole_gym.validation: each check returns the value as a Python number or raises the one
message form, naming the option, the bad value and what is allowed."""

import math

import numpy as np
import pytest

from scole_gym.validation import check_bool, check_choice, check_int, check_number, check_positive, check_whole, parse_number


@pytest.mark.parametrize("call, message", [
    (lambda: check_int("n_modes", 0, 1, 40), "n_modes=0 is not allowed; allowed: an integer in [1, 40]"),
    (lambda: check_int("n_modes", 4.0, 1, 40), "n_modes=4.0 is not allowed; allowed: an integer in [1, 40]"),
    (lambda: check_int("seed", True), "seed=True is not allowed; allowed: an integer"),
    (lambda: check_int("steps", -1, 0), "steps=-1 is not allowed; allowed: an integer >= 0"),
    (lambda: check_number("w", math.nan, 0), "w=nan is not allowed; allowed: a finite number >= 0"),
    (lambda: check_number("x", 1.0, 0, 1.0, hi_open=True), "x=1.0 is not allowed; allowed: a finite number in [0, 1.0)"),
    (lambda: check_positive("control_dt", -0.1), "control_dt=-0.1 is not allowed; allowed: a finite number > 0"),
    (lambda: check_positive("dt", "1"), "dt='1' is not allowed; allowed: a finite number > 0"),
    (lambda: check_whole("--timesteps", 12.5, 1), "--timesteps=12.5 is not allowed; allowed: a whole number >= 1"),
    (lambda: check_whole("n", math.inf, 1), "n=inf is not allowed; allowed: a whole number >= 1"),
    (lambda: check_choice("mode", "best", ("min", "max")), "mode='best' is not allowed; allowed: ['min', 'max']"),
    (lambda: check_bool("zero_init", 1), "zero_init=1 is not allowed; allowed: True or False"),
    (lambda: parse_number("seeds[]", "x", integer=True, where="f.yaml"), "f.yaml: seeds[]='x' is not allowed; allowed: an integer"),
    (lambda: parse_number("lr", True), "lr=True is not allowed; allowed: a number"),
    (lambda: check_int("k", 0, 1, allowed="None or an integer >= 1"), "k=0 is not allowed; allowed: None or an integer >= 1"),
])
def test_bad_values_name_option_value_and_what_is_allowed(call, message):
    with pytest.raises(ValueError) as exc:
        call()
    assert str(exc.value) == message


def test_good_values_come_back_as_python_numbers():
    assert check_int("n", np.int64(3), 1, 40) == 3 and type(check_int("n", np.int64(3))) is int
    assert check_number("x", np.float32(0.5), 0, 1) == 0.5 and type(check_number("x", 1, 0)) is float
    assert check_whole("n", 1e6, 1) == 1_000_000 and type(check_whole("n", 5.0)) is int
    assert parse_number("lr", "1e-4") == 1e-4 and parse_number("n", "2e3", integer=True) == 2000
    assert check_choice("mode", "min", ("min", "max")) == "min"
    assert check_bool("flag", np.bool_(False)) is False and check_bool("flag", True) is True
    with pytest.raises(ValueError):
        check_int("flag", np.bool_(True))
