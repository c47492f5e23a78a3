"""A first run's long compilation is announced (once), a cached step's quick load is not."""

from __future__ import annotations

import logging
import sys
import threading
import time
import types

import pytest

from hybridctl.simulation.steppers import _DirectCall


def command() -> None:
    """Stands for the compiled function: only its name is read."""


class _Dispatcher:
    py_func = staticmethod(command)

    def __init__(self, seconds: float) -> None:
        self.seconds = seconds

    def compile(self, signature: tuple) -> object:
        time.sleep(self.seconds)
        return lambda *args: sum(args)


@pytest.fixture
def quick_notice(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(_DirectCall, "NOTICE_AFTER", 0.05)
    monkeypatch.setattr(_DirectCall, "_announced", set())


def _notices(caplog: pytest.LogCaptureFixture) -> list[str]:
    return [r.getMessage() for r in caplog.records if "numba is compiling" in r.getMessage()]


def test_a_long_compilation_is_announced_once_per_function_and_subject(
    quick_notice: None, caplog: pytest.LogCaptureFixture
) -> None:
    owner = types.SimpleNamespace()
    with caplog.at_level(logging.INFO, logger="hybridctl.simulation.steppers"):
        for name, subject in (("first", "law (A)"), ("second", "law (A)"), ("third", "law (B)")):
            call = _DirectCall(owner, name, _Dispatcher(0.3), subject)
            assert call(1, 2) == 3
            assert getattr(owner, name)(3, 4) == 7  # the entry point, put in place of the call
    first, second = _notices(caplog)
    assert "command for law (A)" in first and "cached on disk" in first
    assert "command for law (B)" in second


def test_a_quick_load_is_not_announced(
    quick_notice: None, caplog: pytest.LogCaptureFixture
) -> None:
    with caplog.at_level(logging.INFO, logger="hybridctl.simulation.steppers"):
        assert _DirectCall(types.SimpleNamespace(), "step", _Dispatcher(0.0), "law (A)")(1, 2) == 3
        time.sleep(0.1)  # past NOTICE_AFTER: a timer left running would announce now
    assert _notices(caplog) == []


def test_the_command_line_prints_a_notice_as_its_own_line(capsys):
    """A notice (hybridctl.cli.commands.NOTICE) asks nothing of the user: not a WARNING but one line
    `hybridctl: …` on stderr; another INFO record is not printed, a warning is."""
    from hybridctl.cli.commands import NOTICE, _Format, _Shown

    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(_Format())
    handler.addFilter(_Shown(verbose=False))
    log = logging.getLogger("hybridctl.test_notice")
    log.addHandler(handler)
    log.setLevel(logging.INFO)
    try:
        log.info("numba is compiling", extra=NOTICE)
        log.info("an info line")
        log.warning("act on this")
    finally:
        log.removeHandler(handler)
    assert capsys.readouterr().err.splitlines() == [
        "hybridctl: numba is compiling",
        "WARNING hybridctl.test_notice: act on this",
    ]


def test_no_notice_timer_outlives_the_call_it_announces() -> None:
    """A cancelled notice timer is joined: its thread, which holds the call and through it the
    stepper and its run's compiled memory, has ended when the call returns (the allocation
    count of tests/test_address_calls.py saw a run's memory outlive it while it had not)."""
    call = _DirectCall(types.SimpleNamespace(), "step", _Dispatcher(0.0), "law (A)")
    assert call(1, 2) == 3
    timers = [t for t in threading.enumerate() if isinstance(t, threading.Timer)]
    assert timers == []
