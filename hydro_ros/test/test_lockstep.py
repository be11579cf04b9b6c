"""The nodes' lockstep bookkeeping without DDS: StampSync, BurstLog and the plant's stepping."""
from __future__ import annotations

import pytest

from hydro_ros.lockstep import BurstLog, LockstepStepping, LoopLatency, StampSync

TOPICS = ["joint_states", "reference", "estimate"]


class Recorder:
    """StampSync's callbacks: the completed steps with their messages, and the resends."""

    def __init__(self, topics=TOPICS, **kw) -> None:
        self.done: list[tuple[int, dict]] = []
        self.repeats: list[int] = []
        self.sync = StampSync(topics, lambda step, msgs: self.done.append((step, msgs)),
                              self.repeats.append, **kw)

    def give(self, step: int, *topics: str) -> None:
        for t in topics:
            self.sync.add(t, step, f"{t}@{step}")


def test_a_step_completes_once_all_its_topics_are_in_whatever_the_order():
    r = Recorder()
    r.give(0, "estimate", "joint_states")
    assert r.done == [] and r.sync.pending_steps == 1
    r.give(0, "reference")
    assert r.done == [(0, {t: f"{t}@0" for t in TOPICS})]
    assert r.sync.last_completed == 0 and r.sync.pending_steps == 0


def test_steps_complete_out_of_order_and_older_incomplete_ones_are_dropped_and_counted():
    r = Recorder()
    r.give(1, "joint_states")                   # step 1 starts, never completes
    r.give(3, "joint_states", "reference")
    r.give(2, *TOPICS)                          # step 2 completes before 3
    assert [s for s, _ in r.done] == [2] and r.sync.dropped == 1      # step 1 gone
    r.give(3, "estimate")
    assert [s for s, _ in r.done] == [2, 3] and r.sync.last_completed == 3
    r.give(2, "reference")                     # stale: older than the last completed
    r.give(1, *TOPICS)
    assert [s for s, _ in r.done] == [2, 3] and r.sync.pending_steps == 0 and r.repeats == []


def test_a_resend_of_the_last_completed_step_calls_on_repeat_once_per_first_topic_message():
    r = Recorder()
    r.give(5, *TOPICS)
    r.give(5, "reference", "estimate")          # other topics of a resend: no repeat
    assert r.repeats == []
    r.give(5, "joint_states")
    r.give(5, "joint_states")
    assert r.repeats == [5, 5] and len(r.done) == 1
    r.give(4, "joint_states")                   # older than the last completed: ignored
    assert r.repeats == [5, 5]


def test_memory_stays_bounded_when_a_topic_never_comes():
    r = Recorder(max_pending=100)
    for k in range(1000):
        r.give(k, "joint_states", "reference")
    assert r.sync.pending_steps == 100 and r.sync.dropped == 900
    assert r.sync.waiting_for("estimate") == list(range(900, 1000))


def test_a_lagging_topic_for_a_step_already_dropped_is_dropped_not_a_crash():
    # a shadow observer lagging on one of its topics (seen 2026-12-20: its heel reader behind its
    # joint_states reader by more than max_pending steps): the late message's step is older than
    # every kept one; it used to be stored, dropped at once, then looked up (KeyError: the node
    # died)
    r = Recorder(topics=["joint_states", "heel"], max_pending=3)
    for k in range(10, 14):
        r.give(k, "joint_states")
    assert r.sync.pending_steps == 3 and r.sync.dropped == 1           # step 10 dropped
    r.give(10, "heel")
    assert r.done == [] and r.sync.dropped == 2 and r.sync.pending_steps == 3
    r.give(11, "heel")                                                  # still kept: completes
    assert [step for step, _ in r.done] == [11]


def test_waiting_for_and_complete_without_one_topic():
    r = Recorder()
    r.give(7, "joint_states", "reference")
    r.give(8, "joint_states")
    assert r.sync.waiting_for("estimate") == [7] and r.sync.waiting_for("reference") == []
    assert not r.sync.complete_without(8, "estimate")        # the reference of 8 is still missing
    assert r.sync.complete_without(7, "estimate")
    assert r.done == [] and r.sync.last_completed == 7           # no callback: the caller answers
    assert r.sync.waiting_for("estimate") == [] and r.sync.pending_steps == 1
    r.give(7, "estimate")                                      # the late estimate is stale now
    assert r.done == []
    assert r.sync.store("reference", 8, "ref") and r.sync.complete_without(8, "estimate")
    assert not r.sync.store("reference", 8, "ref")             # completed: nothing kept
    assert r.sync.pending_steps == 0 and r.sync.last_completed == 8


class Log:
    def __init__(self) -> None:
        self.lines: list[str] = []

    def warning(self, message: str) -> None:
        self.lines.append(message)


def test_burst_log_logs_once_when_a_burst_starts_and_once_when_it_ends():
    log = Log()
    b = BurstLog(log, "rejected commands")
    b.accept()
    assert log.lines == []
    for k in range(4):
        b.reject(f"step {k}")
    assert log.lines == ["rejected commands: step 0 (logged once per burst)"] and b.in_burst == 4
    b.accept()
    b.accept()
    assert log.lines[1:] == ["burst of 4 rejected commands ended (4 in all)"] and b.in_burst == 0
    b.reject("step 9")
    b.accept()
    assert b.total == 5 and log.lines[2:] == ["rejected commands: step 9 (logged once per burst)",
                                              "burst of 1 rejected commands ended (5 in all)"]


class Clock:
    def __init__(self, t: float = 100.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


class FakePlant:
    """Counts its steps and remembers each command it was stepped with."""

    def __init__(self) -> None:
        self.steps = 0
        self.applied: list[float] = []

    def step(self, volts: float) -> None:
        self.applied.append(volts)
        self.steps += 1


def stepping(final_step=1000, holding=False, mode="lockstep", wait=1.0, timeout=0.05):
    plant, clock, log = FakePlant(), Clock(), Log()
    st = LockstepStepping(plant, plant.step, final_step=final_step, period=1e-3, null_command=0.0,
                          command_wait=wait, command_timeout=timeout, holding=holding,
                          timeout_log=BurstLog(log, "command timeouts"), mode=mode, clock=clock)
    return st, plant, clock, log


def test_lockstep_steps_on_the_command_of_the_current_step_only():
    st, plant, clock, _ = stepping()
    st.accept(1, 2.0)                           # for a step the plant is not at: kept, no step
    assert plant.applied == [] and st.command_step == 1
    st.accept(0, 1.0)                           # older than the one we have: ignored
    assert plant.applied == [] and st.command == 2.0
    st, plant, clock, _ = stepping()
    for k, v in enumerate([1.0, -2.0, 3.5]):
        st.accept(k, v)
    assert plant.applied == [1.0, -2.0, 3.5] and st.missing == 0


def test_no_step_without_a_command_before_the_first_valid_command_arrived():
    st, plant, clock, _ = stepping(wait=0.02)
    clock.t += 60.0
    st.watch()
    assert plant.applied == []                  # not armed: nothing is connected yet


def test_a_missing_command_holds_the_last_one_while_it_is_young_then_the_valve_goes_to_null():
    st, plant, clock, log = stepping(wait=0.25, timeout=0.003)
    st.accept(0, 4.0)
    assert plant.applied == [4.0]
    clock.t += 0.25
    st.watch()                                  # exactly command_wait: not yet overdue
    assert plant.steps == 1
    for _ in range(5):
        clock.t += 0.2501
        st.watch()
    # the command of step 0 is 1, 2, 3 ms old at steps 1..3 (<= 3 ms: held), then null
    assert plant.applied == [4.0, 4.0, 4.0, 4.0, 0.0, 0.0]
    assert st.missing == 5 and st.timeouts == 2
    assert log.lines == ["command timeouts: no valid command for 4 ms of sim time at step 4 "
                         "(logged once per burst)"]
    st.accept(6, -1.0)                          # the loop is back: the burst ends
    assert plant.applied[-1] == -1.0
    assert log.lines[-1] == "burst of 2 command timeouts ended (2 in all)"


def test_a_rejected_command_of_the_current_step_fails_safe_at_once():
    st, plant, clock, _ = stepping(timeout=0.05)
    st.accept(0, 2.0)
    st.reject(1)                                # no waiting for command_wait
    assert plant.applied == [2.0, 2.0] and st.missing == 1
    st.reject(5)                                # not the current step: nothing
    assert plant.steps == 2


def test_a_held_plant_steps_only_after_start_even_if_the_command_is_in():
    st, plant, clock, _ = stepping(holding=True, wait=0.02)
    st.accept(0, 1.5)
    clock.t += 10.0
    st.watch()
    assert plant.applied == [] and st.holding
    assert st.start() == "started"
    assert plant.applied == [1.5]               # the command of the held step was already in
    # a request sent again (its answer lost) changes nothing: not the step, not the timing
    published, clock.t = st.published_wall, clock.t + 1.0
    assert st.start() == "already running" and plant.steps == 1
    assert st.published_wall == published


def test_stepping_stops_at_the_final_step():
    st, plant, clock, _ = stepping(final_step=2, wait=0.02)
    for k in range(4):
        st.accept(k, 1.0)
    clock.t += 1.0
    st.watch()
    assert plant.steps == 2 and st.finished


def test_realtime_steps_every_tick_on_the_newest_command_and_nulls_a_stale_one():
    st, plant, clock, _ = stepping(mode="realtime", timeout=0.05)
    st.tick()
    assert plant.applied == []                  # the loop starts with the first command
    st.accept(0, 2.0)
    assert plant.applied == []                  # realtime does not step on a command
    st.tick()
    st.tick()                                   # the command of step 0 at step 1: late
    clock.t += 0.0501
    st.tick()
    assert plant.applied == [2.0, 2.0, 0.0] and st.late == 1 and st.timeouts == 1


def test_realtime_nulls_a_fresh_command_computed_from_an_old_measurement():
    # a link back after a break: the controller answers the backlog of measurements, so
    # commands for steps long gone arrive new; the plant must not put them on the valve
    st, plant, clock, _ = stepping(mode="realtime", timeout=0.05)
    st.accept(0, 2.0)
    for _ in range(300):                        # the break: 300 ticks on no new command
        clock.t += 1e-3
        st.tick()
    assert plant.applied[-1] == 0.0 and plant.steps == 300
    st.accept(10, -10.0)                        # just arrived, computed for step 10
    st.tick()
    st.accept(249, -10.0)                       # the last of the backlog: 52 ms old
    st.tick()
    st.accept(252, -5.0)                        # 50 ms old: still within command_timeout
    st.tick()
    st.accept(303, 1.0)                         # a fresh one
    st.tick()
    assert plant.applied[-4:] == [0.0, 0.0, -5.0, 1.0]


@pytest.mark.parametrize("null", [0.0, [0.0, 0.0, 0.0]])
def test_the_null_command_is_whatever_the_plant_takes(null):
    plant, clock = FakePlant(), Clock()
    st = LockstepStepping(plant, plant.step, final_step=10, period=1e-3, null_command=null,
                          command_wait=0.02, command_timeout=0.001, holding=False,
                          timeout_log=BurstLog(Log(), "t"), clock=clock)
    assert st.command == null
    st.accept(0, "first")
    for _ in range(3):
        clock.t += 0.03
        st.watch()
    assert plant.applied == ["first", "first", null, null]


def test_realtime_steps_at_null_while_guarded_and_forgets_the_commands_of_before():
    st, plant, clock, _ = stepping(mode="realtime")
    st.accept(0, 4.0)
    st.tick()
    assert plant.applied == [4.0]
    st.accept(1, 10.0)                 # say, the intruder's, before the graph showed it
    st.guard(True)
    for _ in range(3):
        clock.t += 1e-3
        st.tick()
    assert plant.applied[1:] == [0.0, 0.0, 0.0] and st.guarded_steps == 3
    st.guard(False)
    clock.t += 1e-3
    st.tick()                          # the 10 V of before is forgotten: null until a new one
    assert plant.applied[-1] == 0.0
    st.accept(5, -2.0)
    clock.t += 1e-3
    st.tick()
    assert plant.applied[-1] == -2.0 and st.guarded_steps == 3


def test_lockstep_steps_on_a_guarded_command_with_the_valve_at_null():
    st, plant, clock, _ = stepping()
    st.accept(0, 3.0)
    st.guard(True)
    st.refuse(1)
    st.refuse(7)                       # not the current step: nothing
    assert plant.applied == [3.0, 0.0] and st.guarded_steps == 1
    clock.t += 2.0
    st.watch()                         # overdue: no command of its own, the null of the guard
    assert plant.applied[-1] == 0.0
    st.guard(False)
    st.accept(3, 1.5)
    assert plant.applied[-1] == 1.5


def test_loop_latency_times_each_step_from_measurement_out_to_command_in():
    now = [0.0]
    latency = LoopLatency(pending=3, clock=lambda: now[0])
    assert latency.diagnostic_values() == {"command_latency_p50_ms": "nan",
                                           "command_latency_p99_ms": "nan", "latency_samples": 0}
    for step, wait in enumerate([0.001, 0.002, 0.004]):
        latency.measurement_out(step)
        now[0] += wait
        latency.command_in(step)
    latency.command_in(7)                      # a command whose measurement never went out
    assert latency.diagnostic_values() == {"command_latency_p50_ms": "2.000",
                                           "command_latency_p99_ms": "4.000", "latency_samples": 3}
    for step in range(10, 15):                 # five measurements, no command for any of them
        latency.measurement_out(step)
    assert sorted(latency.sent) == [12, 13, 14]     # the oldest two forgotten
