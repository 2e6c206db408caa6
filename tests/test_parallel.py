"""fork_map: forked tasks give what the serial loop gives, in order, errors included."""

from __future__ import annotations

import os
import sys

import pytest

from ubf_verify.errors import UserInputError
from ubf_verify.parallel import default_processes, fork_map


def test_results_in_order_and_equal_to_the_serial_loop():
    data = {"offset": 10}  # built here, read by the children without pickling

    def task(i):
        return (i * i + data["offset"], os.getpid())

    forked = fork_map(task, 7, 2)
    serial = fork_map(task, 7, 1)
    assert [r for r, _ in forked] == [r for r, _ in serial] == [i * i + 10 for i in range(7)]
    assert {pid for _, pid in serial} == {os.getpid()}
    if default_processes() > 1 and sys.platform.startswith("linux"):
        assert os.getpid() not in {pid for _, pid in forked}  # really in other processes


def test_an_error_in_a_child_reaches_the_caller():
    def task(i):
        if i == 3:
            raise UserInputError("member 3: bad")
        return i

    with pytest.raises(UserInputError, match="member 3: bad"):
        fork_map(task, 5, 2)
