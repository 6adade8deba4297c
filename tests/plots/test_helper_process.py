"""The figure helper process: a call comes back as it would here, an error is raised here, and
a process that is gone leaves the call to this process."""

from __future__ import annotations

import math
import operator

import pytest

from sumo_lc.plots.helper_process import FigureProcess


def test_a_call_comes_back_with_its_result():
    helper = FigureProcess()
    try:
        assert helper.submit(math.ldexp, 0.75, 4)
        assert helper.result(math.ldexp, 0.75, 4) == 12.0
        assert helper.submit(operator.add, "a", "b")  # the process serves call after call
        assert helper.result(operator.add, "a", "b") == "ab"
    finally:
        helper.close()


def test_an_error_of_the_call_is_raised_here():
    helper = FigureProcess()
    try:
        helper.submit(int, "not a number")
        with pytest.raises(ValueError, match="not a number"):
            helper.result(int, "not a number")
    finally:
        helper.close()


def test_a_process_that_died_leaves_the_call_to_this_one():
    helper = FigureProcess()
    assert helper._proc is not None
    helper._proc.kill()
    helper._proc.wait()
    helper.submit(math.ldexp, 0.5, 3)
    assert helper.result(math.ldexp, 0.5, 3) == 4.0
    helper.close()
    helper.close()  # closing twice is harmless
