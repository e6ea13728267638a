"""check_choice: the one wording of "must be one of" errors (its basic message: tests/test_pool.py)."""

from __future__ import annotations

import pytest

from coman_run_env.validation import check_choice


def test_check_choice_accepts_a_listed_value():
    check_choice("mode", "b", ("a", "b"))


def test_check_choice_names_what_else_is_accepted():
    with pytest.raises(ValueError, match=r"unknown profile 'z'; expected one of \('a',\) or a callable$"):
        check_choice("profile", "z", ("a",), alternative="a callable")
