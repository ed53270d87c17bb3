"""The executors: results in the items' order, unordered results with their indices, worker processes."""

from __future__ import annotations

import os

import pytest

from planner import Executor, ProcessExecutor, SerialExecutor, SolveContext


def square(x: int) -> int:
    return x * x


def pid(_: int) -> int:
    return os.getpid()


def test_serial_executor_runs_in_order_in_this_process():
    ex = SerialExecutor()
    assert isinstance(ex, Executor) and ex.workers == 1
    assert ex.map(square, range(5)) == [0, 1, 4, 9, 16]
    assert list(ex.imap_unordered(square, [3, 4])) == [(0, 9), (1, 16)]
    assert set(ex.map(pid, range(3))) == {os.getpid()}


def test_nobody_chose_an_executor_by_default():
    assert SolveContext().executor is None


def test_process_executor_keeps_the_order_and_uses_other_processes():
    with ProcessExecutor(2) as ex:
        assert isinstance(ex, Executor) and ex.workers == 2
        assert ex.map(square, range(6)) == [0, 1, 4, 9, 16, 25]
        assert sorted(ex.imap_unordered(square, [2, 3, 4])) == [(0, 4), (1, 9), (2, 16)]
        assert os.getpid() not in ex.map(pid, range(4))
        assert ex.map(pid, [0]) == [os.getpid()]  # a single item runs in-process


def test_one_worker_runs_in_process_and_zero_is_refused():
    ex = ProcessExecutor(1)
    assert ex.map(pid, range(3)) == [os.getpid()] * 3
    assert list(ex.imap_unordered(square, [5])) == [(0, 25)]
    ex.close()
    with pytest.raises(ValueError, match="workers must be >= 1"):
        ProcessExecutor(-1)
