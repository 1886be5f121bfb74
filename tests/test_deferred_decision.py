"""One decision per cycle on the lockstep twin (issue 11's hot path).

The twin's plant moves only inside ``step()``, so the supervisor's decision
on a new sample waits for the first command on it, or is made before the
physics moves again.  The reference is the same platform forced to decide
at once on every sample (``_defers_ticks = False``, what every non-lockstep
backend does): the plant must integrate exactly the same efforts, and a
``read()`` must show a sample's faults as early as the reference does.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import footpad
from footpad.state import FaultCode, Mode

URL = "sim://right?homed=1&noise=0.2"


def _pair() -> tuple[Any, Any]:
    deferred = footpad.open(URL)
    reference = footpad.open(URL)
    reference._defers_ticks = False  # the reference: decide at once on every sample
    assert type(deferred)._defers_ticks is True
    return deferred, reference


# one cycle's action: (read first?, command or hold, effort scale on d1, d2, theta)
_cycles = st.lists(
    st.tuples(st.booleans(), st.booleans(), st.floats(-400.0, 400.0), st.floats(-400.0, 400.0),
              st.floats(-8.0, 8.0)),
    min_size=20, max_size=150,
)


@settings(max_examples=15, deadline=None)
@given(_cycles)
def test_the_plant_integrates_the_same_efforts_as_deciding_on_every_sample(cycles: list[Any]) -> None:
    deferred, reference = _pair()
    with deferred, reference:
        for p in (deferred, reference):
            p.enable()
        for read_first, command, a, b, c in cycles:
            outs = []
            for p in (deferred, reference):
                state = p.read() if read_first else None
                applied = None
                if command and p.mode is Mode.ENABLED:
                    applied = p.command_effort([a, b, c, 0.0, 0.0]).tolist()
                p.step()
                # the state read (not its effort: the twin applies now what the last decision wrote;
                # the reference already decided on this sample, the deferred one decides at the command)
                seen = None if state is None else (state.mode, [f.code for f in state.faults], state.seq,
                                                    state.q.tolist(), state.dq.tolist(), state.wrench.tolist(),
                                                    state.tip.tolist())
                outs.append((applied, seen,
                             p.twin.q.tolist(), p.twin.dq.tolist(), p.mode, [f.code for f in p.faults]))
            assert outs[0] == outs[1]
        # the held request and the walls: a last stretch without commands until the watchdog trips
        for _ in range(200):
            for p in (deferred, reference):
                p.step()
            s0, s1 = deferred.read(), reference.read()
            assert (s0.mode, [f.code for f in s0.faults]) == (s1.mode, [f.code for f in s1.faults])
            assert deferred.twin.q.tolist() == reference.twin.q.tolist()


def test_a_read_between_step_and_command_shows_the_samples_watchdog_fault() -> None:
    deferred, reference = _pair()
    with deferred, reference:
        trips = []
        for p in (deferred, reference):
            p.enable()
            p.command_effort([1.0, 0.0, 0.0, 0.0, 0.0])
            period = p.safety_config.watchdog_period
            assert period is not None
            k = 0
            while p.read().mode is not Mode.FAULTED:
                p.step()
                k += 1
                assert k < 10 * period / p.period
            trips.append((k, [f.code for f in p.read().faults]))
        assert trips[0] == trips[1]
        assert trips[0][1] == [FaultCode.WATCHDOG]
        assert np.all(deferred.twin.effort == 0.0)


def test_the_pending_decision_is_made_before_the_physics_moves() -> None:
    with footpad.open(URL) as p:
        p.enable()
        p.command_effort([2.0, 0.0, 0.0, 0.0, 0.0])
        p.step()
        assert p._sample_waiting  # the sample waits for a read, a command or the next step
        t_sample = p.clock()
        assert p.decision is not None and p.decision.t < t_sample
        p.step()  # decides on the waiting sample first, then moves the plant
        assert p.decision.t == pytest.approx(t_sample)


def test_a_platform_with_a_cycle_hook_decides_on_every_sample_at_once() -> None:
    with footpad.open(URL) as p:
        seen: list[float] = []
        p.add_cycle_hook(lambda platform, state: seen.append(platform.decision.t))
        p.enable()
        p.command_effort([2.0, 0.0, 0.0, 0.0, 0.0])
        for _ in range(3):
            p.step()
            assert not p._undecided
            assert p.decision is not None and p.decision.t == p.clock()
        assert seen == pytest.approx([0.001 * k + seen[0] for k in range(3)])


def test_each_sample_is_read_from_the_device_once() -> None:
    """The deferred cycle reads its sample when it is first needed: one device read per
    cycle of ``read / command / step`` (the reference reads twice), the same sample values
    (the effort differs while it ramps: the reference decided at the step, the deferred
    platform at the command)."""
    deferred, reference = _pair()
    counts = {}
    with deferred, reference:
        for name, p in (("deferred", deferred), ("reference", reference)):
            inner = p._read_device
            calls = [0]

            def counting(inner: Any = inner, calls: list[int] = calls) -> Any:
                calls[0] += 1
                return inner()

            p._read_device = counting  # type: ignore[method-assign]
            p.enable()
            calls[0] = 0
            states = []
            for k in range(50):
                s = p.read()
                states.append((s.seq, s.q.tolist(), s.dq.tolist(), s.wrench.tolist(), s.tip.tolist()))
                p.command_effort([0.5 * np.sin(0.1 * k), 0.0, 0.0, 0.0, 0.0])
                p.step()
            counts[name] = (calls[0], states)
        assert counts["deferred"][0] == 50
        assert counts["reference"][0] == 100
        assert counts["deferred"][1] == counts["reference"][1]


def test_one_decision_per_cycle_and_it_waits_for_the_command() -> None:
    """``read / command / step``: the deferred twin decides once per cycle (at the command;
    the read only checks), the reference twice (at the step and at the command)."""
    deferred, reference = _pair()
    with deferred, reference:
        counts = {}
        for name, p in (("deferred", deferred), ("reference", reference)):
            sup = p._supervisor
            inner = sup.decide
            calls = [0]

            def counting(*args: Any, inner: Any = inner, calls: list[int] = calls) -> Any:
                calls[0] += 1
                return inner(*args)

            sup.decide = counting  # type: ignore[method-assign]
            p.enable()
            calls[0] = 0
            for k in range(40):
                p.read()
                p.command_effort([0.5 * np.sin(0.1 * k), 0.0, 0.0, 0.0, 0.0])
                p.step()
            counts[name] = calls[0]
        assert counts == {"deferred": 40, "reference": 80}


def test_a_sample_read_by_command_force_alone_is_decided_before_the_physics_moves() -> None:
    """``force_to_effort`` reads the waiting sample but commands nothing: its decision still
    waits, and the next step makes it on that sample before the plant moves."""
    with footpad.open(URL) as p:
        p.enable()
        p.command_effort([2.0, 0.0, 0.0, 0.0, 0.0])
        p.step()
        t_sample = p.clock()
        p.force_to_effort([1.0, 0.0, 0.0])
        assert not p._sample_waiting and p.decision is not None and p.decision.t < t_sample
        p.step()
        assert p.decision.t == pytest.approx(t_sample)


def test_command_force_uses_the_waiting_sample() -> None:
    """After a step the new sample waits unread; ``force_to_effort`` / ``command_force`` without
    ``q`` must still use it (not the sample before the step)."""
    with footpad.open(URL) as p:
        p.enable()
        p.command_effort([20.0, -20.0, 0.5, 0.0, 0.0])
        for _ in range(30):
            p.step()  # the twin moves: consecutive samples differ
        p.command_effort([20.0, -20.0, 0.5, 0.0, 0.0])
        p.step()
        assert p._sample_waiting
        before = list(p._newest_lists[0])  # the sample before this step
        tau = p.force_to_effort([1.0, 2.0, -3.0])
        now = p.read().q
        assert now.tolist() != before
        np.testing.assert_array_equal(tau, p.force_to_effort([1.0, 2.0, -3.0], q=now))
