"""The controller's observer supervision without ROS: swaps, failover, grace, safe state."""
from __future__ import annotations

import pytest

from hydro_controller.supervision import (ACTIVATION_GRACE, CATCH_UP_WALL, ObserverSupervisor,
                                          SafeState, Switch, parse_schedule)

T = 1e-3          # control period [s]
BOTH = {"nec_observer", "bilinear_observer"}


def supervisor(mode="lockstep", periods=50, schedule="", now=100.0, active="nec_observer"):
    return ObserverSupervisor(active, T, mode, periods, now, "estimate", schedule)


def test_schedule_parsing_sorts_by_time_and_strips_names():
    assert parse_schedule(" 3.0:bilinear_observer ; 1.5: nec_observer;;") == [
        (1.5, "nec_observer"), (3.0, "bilinear_observer")]
    assert parse_schedule("") == []
    assert parse_schedule("0:a:b") == [(0.0, "a:b")]


@pytest.mark.parametrize("text, message", [
    ("1.5", "swap_schedule item '1.5' is not 'time:node'"),
    ("soon:nec_observer", "swap_schedule item 'soon:nec_observer' is not 'time:node'"),
    ("-1:nec_observer", "swap_schedule item '-1:nec_observer' needs a time >= 0 and a node name"),
    ("2.0: ", "swap_schedule item '2.0:' needs a time >= 0 and a node name"),
    ("nan:nec", "swap_schedule item 'nan:nec' needs a time >= 0 and a node name"),
    ("inf:nec", "swap_schedule item 'inf:nec' needs a time >= 0 and a node name"),
])
def test_bad_schedule_items_are_refused_naming_the_item(text, message):
    with pytest.raises(ValueError, match="^" + message.replace("(", r"\(").replace(")", r"\)")):
        parse_schedule(text)


def test_a_scheduled_swap_happens_at_its_step_and_deactivates_the_old_observer():
    sv = supervisor(schedule="1.5:bilinear_observer;3.0:nec_observer")
    assert not sv.swap_due(1499)
    assert sv.swap_due(1500)
    (switch,) = sv.scheduled(1500, 101.0, BOTH)
    event = "step 1500 (t = 1.500 s): nec_observer -> bilinear_observer (scheduled swap)"
    assert switch == Switch(activate="bilinear_observer", deactivate="nec_observer", step=1500,
                            event=event, failover=False)
    assert sv.active == "bilinear_observer" and sv.swaps == [switch.event] and sv.failovers == []
    # a step jumped over (realtime) still swaps, at the step it is seen
    (back,) = sv.scheduled(3007, 102.0, {"nec_observer"})
    assert back.step == 3007 and back.deactivate is None      # the old one is gone from the graph
    assert not sv.swap_due(10 ** 6)


def test_a_planned_swap_needs_an_observer_on_the_graph_and_a_time_not_past():
    sv = supervisor()
    assert sv.plan("nec_observer", -1.0, BOTH, last_step=10) is None     # already active: nothing
    with pytest.raises(ValueError, match=r"^no observer node 'nec_fast' offers 'estimate'; "
                                         r"on the graph: bilinear_observer, nec_observer$"):
        sv.plan("nec_fast", 2.0, BOTH, last_step=10)
    with pytest.raises(ValueError, match="on the graph: none"):
        sv.plan("nec_fast", 2.0, set(), last_step=10)
    with pytest.raises(ValueError, match=r"^swap_at 0.01 s is already past \(sim time 0.01 s\)$"):
        sv.plan("bilinear_observer", 0.01, BOTH, last_step=10)
    assert sv.plan("bilinear_observer", -1.0, BOTH, last_step=10) == 11     # < 0: the next step
    assert sv.plan("bilinear_observer", 2.0, BOTH, last_step=10) == 2000
    assert not sv.swap_due(10) and sv.swap_due(11)
    (switch,) = sv.scheduled(2000, 101.0, BOTH)       # the second is to the observer now active
    assert switch.step == 2000 and sv.active == "bilinear_observer" and len(sv.swaps) == 1


def lockstep_armed(now=100.0):
    """Return a lockstep supervisor whose active observer has delivered step 0."""
    sv = supervisor(now=now)
    assert sv.delivered("nec_observer", 0, now)
    return sv


def test_lockstep_failover_after_exactly_the_timeout_and_not_before():
    sv = lockstep_armed()
    assert sv.failover_wall == 0.5                             # max(50 periods, 0.5 s)
    assert sv.failover_step(100.0, waiting=[]) is None
    assert sv.failover_step(100.25, waiting=[7]) is None       # the wait starts now
    assert sv.failover_step(100.74, waiting=[7]) is None
    assert sv.failover_step(100.75, waiting=[7, 8]) == 7       # 0.5 s: the oldest waiting step
    decision = sv.fail_over(7, 100.75, BOTH)
    assert isinstance(decision, Switch) and decision.failover
    assert decision.activate == "bilinear_observer"
    assert sv.failovers == ["step 7 (t = 0.007 s): nec_observer -> bilinear_observer "
                            "(failover: no estimate from 'nec_observer')"]


def test_lockstep_an_observer_answering_its_backlog_is_late_not_failed():
    # a shadow swapped in while it lagged the loop publishes the steps it is behind on first
    # (seen 2026-12-20: a late-started observer 150-340 steps behind, failed over at the swap)
    sv = lockstep_armed()
    sv.failover_step(100.0, waiting=[9000])
    for k, now in enumerate((100.2, 100.4, 100.6, 100.8, 101.0)):
        assert sv.delivered("nec_observer", 8000 + k, now)              # older steps: alive
        assert sv.failover_step(now + 0.05, waiting=[9000]) is None      # waiting > 0.5 s
    assert sv.failover_step(101.49, waiting=[9000]) is None               # silent 0.49 s
    assert sv.failover_step(101.5, waiting=[9000]) == 9000                # silent 0.5 s: failed


def test_the_wait_restarts_when_a_step_completes_or_nothing_waits():
    sv = lockstep_armed()
    sv.failover_step(100.0, waiting=[3])
    sv.step_complete()                                         # step 3 was answered after all
    assert sv.failover_step(100.4, waiting=[4]) is None
    assert sv.failover_step(100.8, waiting=[4]) is None        # 0.4 s of waiting for step 4
    assert sv.failover_step(100.9, waiting=[4]) == 4
    sv = lockstep_armed()
    sv.failover_step(100.0, waiting=[3])
    sv.failover_step(100.3, waiting=[])
    assert sv.failover_step(100.6, waiting=[3]) is None


def test_the_timeout_is_k_periods_when_that_is_longer_than_half_a_second():
    sv = supervisor(periods=2000)
    sv.delivered("nec_observer", 0, 100.0)
    sv.failover_step(100.0, waiting=[1])
    assert sv.failover_step(101.99, waiting=[1]) is None
    assert sv.failover_step(102.0, waiting=[1]) == 1


def test_failover_is_armed_only_once_the_active_observer_delivered():
    sv = supervisor()
    for t in (100.0, 101.0, 200.0):                       # never delivered: a start-up failure
        assert sv.failover_step(t, waiting=[0]) is None
    assert not sv.delivered("bilinear_observer", 0, 200.0)     # a shadow does not count
    assert sv.failover_step(200.5, waiting=[0]) is None
    assert sv.delivered("nec_observer", 0, 201.0)
    sv.failover_step(201.0, waiting=[1])
    assert sv.failover_step(201.5, waiting=[1]) == 1


def test_no_failover_within_the_activation_grace_of_a_new_observer():
    sv = lockstep_armed()
    sv.failover_step(100.0, waiting=[5])
    switch = sv.fail_over(sv.failover_step(100.5, waiting=[5]), 100.5, BOTH)
    assert switch.activate == "bilinear_observer"
    # the new observer has not delivered yet: within the grace nothing, not even the wait starts
    assert sv.failover_step(100.5 + ACTIVATION_GRACE - 0.01, waiting=[5]) is None
    assert sv.failover_step(100.5 + ACTIVATION_GRACE, waiting=[5]) is None    # armed: wait starts
    assert sv.failover_step(100.5 + ACTIVATION_GRACE + 0.5, waiting=[5]) == 5
    back = sv.fail_over(5, 103.0, BOTH)
    assert back.activate == "nec_observer" and len(sv.failovers) == 2
    # a new observer that delivers is armed at once
    sv.delivered("nec_observer", 6, 103.1)
    sv.failover_step(103.2, waiting=[7])
    assert sv.failover_step(103.7, waiting=[7]) == 7


def test_the_grace_restarts_when_the_new_observer_confirms_its_activation():
    # a lagging shadow takes the activation request after its backlog (seen 2026-12-20: activated
    # while its queue still held seconds of the loop's messages): the grace runs from then
    sv = lockstep_armed()
    switch = sv.fail_over(7, 100.0, BOTH)
    sv.activated("nec_observer", 101.0)                      # not the active one: no effect
    sv.activated("bilinear_observer", 101.8)
    # without the confirmation armed at 102.0, failed at 102.5; now still in its grace
    assert sv.failover_step(100.0 + ACTIVATION_GRACE, waiting=[8]) is None
    assert sv.failover_step(100.0 + ACTIVATION_GRACE + 0.5, waiting=[8]) is None
    assert sv.failover_step(101.8 + ACTIVATION_GRACE, waiting=[8]) is None    # armed: wait starts
    assert sv.failover_step(101.8 + ACTIVATION_GRACE + 0.5, waiting=[8]) == 8
    assert switch.activate == "bilinear_observer"
    # once it delivered, a late confirmation changes nothing
    sv = lockstep_armed()
    sv.fail_over(7, 100.0, BOTH)
    sv.delivered("bilinear_observer", 7, 100.1)
    sv.activated("bilinear_observer", 105.0)
    sv.failover_step(100.2, waiting=[8])
    assert sv.failover_step(100.7, waiting=[8]) == 8


def test_with_no_standby_the_safe_state_until_an_observer_returns():
    sv = lockstep_armed()
    sv.failover_step(100.0, waiting=[9])
    step = sv.failover_step(100.5, waiting=[9])
    assert sv.fail_over(step, 100.5, {"nec_observer"}) == SafeState(step=9, entered=True)
    assert sv.safe_state and sv.failovers == []
    sv.failover_step(100.6, waiting=[10])
    step = sv.failover_step(101.1, waiting=[10])
    assert sv.fail_over(step, 101.1, set()) == SafeState(10, entered=False)
    assert sv.recover(set(), 11, 101.5) is None and sv.safe_state
    switch = sv.recover({"bilinear_observer"}, 12, 102.0)
    assert (switch.activate, switch.deactivate, switch.step) == ("bilinear_observer", None, 12)
    assert not sv.safe_state
    assert sv.failovers[-1].endswith("(failover: an observer is available again)")
    assert sv.recover(BOTH, 13, 103.0) is None                 # not in the safe state: no switch


def test_the_safe_state_ends_when_the_active_observer_delivers_again():
    sv = lockstep_armed()
    sv.failover_step(100.0, waiting=[9])
    sv.fail_over(9, 100.5, set())
    assert sv.safe_state
    assert sv.delivered("nec_observer", 12, 104.0)
    assert not sv.safe_state and sv.active == "nec_observer"


def test_realtime_failover_needs_k_periods_of_sim_time_and_silence_of_wall_time():
    sv = supervisor(mode="realtime", periods=50)
    sv.delivered("nec_observer", 100, 100.0)
    assert sv.failover_step(100.2, measured_step=None) is None       # no measurement yet
    assert sv.failover_step(100.6, measured_step=150) is None        # 50 periods behind: not more
    assert sv.failover_step(100.49, measured_step=151) is None   # 51 behind, silent 0.49 s only
    assert sv.failover_step(100.5, measured_step=151) == 151         # and 0.5 s silent
    sv.delivered("nec_observer", 151, 100.6)                         # late but alive
    assert sv.failover_step(101.0, measured_step=400) is None    # silent 0.4 s: a loaded machine
    assert sv.failover_step(101.1, measured_step=400) == 400


def test_realtime_silence_after_a_switch_counts_from_the_switch():
    sv = supervisor(mode="realtime", periods=50)
    sv.delivered("nec_observer", 10, 100.0)
    sv.fail_over(sv.failover_step(100.5, measured_step=100), 100.5, BOTH)
    assert sv.active == "bilinear_observer"
    # the new observer's silence is counted from the switch, armed after the grace
    assert sv.failover_step(102.49, measured_step=3000) is None
    assert sv.failover_step(102.5, measured_step=3000) == 3000


def test_realtime_ignores_the_lockstep_waiting_list_and_vice_versa():
    rt = supervisor(mode="realtime")
    rt.delivered("nec_observer", 0, 100.0)
    assert rt.failover_step(200.0, waiting=[1, 2]) is None
    ls = lockstep_armed()
    assert ls.failover_step(200.0, measured_step=10 ** 6) is None
    with pytest.raises(ValueError, match="mode must be lockstep or realtime"):
        supervisor(mode="fast")


def test_a_lockstep_swap_waits_for_its_target_to_catch_up_and_says_how_far_behind_it_was():
    # a late shadow swapped in republishes its last estimate (an old step) on activation and
    # then works through its backlog; on a loaded machine it may stall for longer than the
    # 0.5 s of an observer that was answering the loop (seen 2026-12-20: failed over at 0.6 s)
    sv = lockstep_armed()
    sv.plan("nec_fast", 10.0, BOTH | {"nec_fast"}, last_step=9000)
    (switch,) = sv.scheduled(10000, 101.0, BOTH | {"nec_fast"})
    assert switch.activate == "nec_fast" and not sv.caught_up
    assert sv.delivered("nec_fast", 8100, 101.1)               # its latest, republished
    assert sv.behind() == ("its newest estimate is of step 8100, 1900 steps (1.900 s) behind "
                           "the switch at step 10000")
    sv.failover_step(101.1, waiting=[10000])
    assert sv.failover_step(101.1 + 0.5, waiting=[10000]) is None          # silent 0.5 s
    assert sv.failover_step(101.1 + CATCH_UP_WALL - 0.01, waiting=[10000]) is None
    assert sv.delivered("nec_fast", 8101, 103.0)                # the backlog, step by step
    assert sv.delivered("nec_fast", 10000, 103.5) and sv.caught_up
    assert sv.behind() == "caught up"
    sv.step_complete()
    # caught up, it is an observer like any other: 0.5 s of silence fails it over
    sv.failover_step(104.0, waiting=[10001])
    assert sv.failover_step(104.5, waiting=[10001]) == 10001
    # one that never catches up is failed over after CATCH_UP_WALL of silence, saying why
    sv = lockstep_armed()
    sv.plan("nec_fast", 10.0, BOTH | {"nec_fast"}, last_step=9000)
    sv.scheduled(10000, 101.0, BOTH | {"nec_fast"})
    sv.delivered("nec_fast", 8100, 101.0)
    sv.failover_step(101.0, waiting=[10000])
    assert sv.failover_step(101.0 + CATCH_UP_WALL - 0.01, waiting=[10000]) is None
    assert sv.failover_step(101.0 + CATCH_UP_WALL, waiting=[10000]) == 10000
    back = sv.fail_over(10000, 103.0, BOTH | {"nec_fast"})
    assert back.activate == "bilinear_observer"
    assert sv.failovers == ["step 10000 (t = 10.000 s): nec_fast -> bilinear_observer (failover: "
                            "no estimate from 'nec_fast', which did not catch up (its newest "
                            "estimate is of step 8100, 1900 steps (1.900 s) behind the switch "
                            "at step 10000))"]
