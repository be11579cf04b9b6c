"""The stray-publisher guard's rule (ROS-free) and the plant's stepping while it is engaged."""
from __future__ import annotations

import json

from hydro_plant.lockstep import BurstLog, LockstepStepping
from hydro_plant.publisher_guard import UNKNOWN_NODE, Publisher, PublisherGuard, foreign, qualified

CMD = "/valve_command"


def pub(node: str, gid: str = "01", topic: str = CMD) -> Publisher:
    return Publisher(topic, node, gid)


def test_names_resolve_in_the_consumer_s_namespace():
    assert qualified("nec_controller", "/") == "/nec_controller"
    assert qualified("nec_controller", "/boat1") == "/boat1/nec_controller"
    assert qualified("/other/nec_controller", "/boat1") == "/other/nec_controller"


def test_only_the_bound_node_once_is_not_foreign():
    own = pub("/nec_controller", "aa")
    assert foreign([own], {"/nec_controller"}) == []
    intruder = pub("/intruder", "bb")
    assert foreign([own, intruder], {"/nec_controller"}) == [intruder]
    # a second suite's controller has the same name: which is ours cannot be told, both foreign
    twin = pub("/nec_controller", "cc")
    assert foreign([own, twin], {"/nec_controller"}) == [own, twin]
    # the same name in another namespace is another node
    assert foreign([pub("/boat2/nec_controller")], {"/nec_controller"}) != []
    # a node the graph does not know by name yet is foreign until it is known
    unknown = pub(f"/_NODE_NAMESPACE_UNKNOWN_/{UNKNOWN_NODE}", "dd")
    assert foreign([own, unknown], {"/nec_controller"}) == [unknown]


def test_any_node_may_publish_where_the_rule_is_none_but_each_name_once():
    a, b = pub("/nec_observer", "1", "/estimate"), pub("/nec_fast", "2", "/estimate")
    assert foreign([a, b], None) == []
    twin = pub("/nec_observer", "3", "/estimate")
    assert foreign([a, b, twin], None) == [a, twin]


def test_the_guard_reports_changes_and_keeps_every_foreign_publisher_it_met():
    events = []
    guard = PublisherGuard({CMD: {"/nec_controller"}},
                           lambda appeared, gone: events.append((appeared, gone)))
    own, intruder = pub("/nec_controller", "aa"), pub("/intruder", "bb")
    assert not guard.check(CMD, [own]) and guard.clear and events == []
    assert guard.check(CMD, [own, intruder]) and not guard.clear
    assert events == [([intruder], [])]
    assert guard.check(CMD, [own, intruder]) and len(events) == 1     # no change, no event
    assert not guard.check(CMD, [own]) and guard.clear
    assert events[-1] == ([], [intruder])
    assert json.loads(guard.seen_json()) == [{"node": "intruder", "namespace": "/", "gid": "bb",
                                              "topic": CMD}]
    assert "/intruder on /valve_command (endpoint gid bb)" in guard.summary([intruder])
    # met first unknown by name, then known: remembered once, by its name
    later = pub(f"/_NODE_NAMESPACE_UNKNOWN_/{UNKNOWN_NODE}", "ee")
    guard.check(CMD, [own, later])
    guard.check(CMD, [own, pub("/ros2cli", "ee")])
    assert [p["node"] for p in json.loads(guard.seen_json())] == ["intruder", "ros2cli"]


def test_an_unknown_node_is_foreign_at_once_where_strict_and_after_the_grace_elsewhere():
    unknown = pub(f"/_NODE_NAMESPACE_UNKNOWN_/{UNKNOWN_NODE}", "ee")
    own = pub("/nec_controller", "ee")
    strict = PublisherGuard({CMD: {"/nec_controller"}})
    assert strict.check(CMD, [unknown])
    assert not strict.check(CMD, [own])            # it was ours: not kept among those met
    assert json.loads(strict.seen_json()) == []
    clock = Clock()
    lenient = PublisherGuard({CMD: {"/nec_controller"}}, unknown_grace=1.0, clock=clock)
    assert not lenient.check(CMD, [unknown])
    clock.t += 0.9
    assert not lenient.check(CMD, [unknown])
    clock.t += 0.2
    assert lenient.check(CMD, [unknown])            # unknown for longer than the grace


class Log:
    def warning(self, message: str) -> None:
        pass


class Clock:
    t = 100.0

    def __call__(self) -> float:
        return self.t


class FakePlant:
    def __init__(self) -> None:
        self.steps = 0
        self.applied: list[float] = []

    def step(self, volts: float) -> None:
        self.applied.append(volts)
        self.steps += 1


def stepping(mode: str):
    plant, clock = FakePlant(), Clock()
    st = LockstepStepping(plant, plant.step, final_step=1000, period=1e-3, null_command=0.0,
                          command_wait=1.0, command_timeout=0.05, holding=False,
                          timeout_log=BurstLog(Log(), "command timeouts"), mode=mode, clock=clock)
    return st, plant, clock


def test_realtime_steps_at_null_while_guarded_and_forgets_the_commands_of_before():
    st, plant, clock = stepping("realtime")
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
    st, plant, clock = stepping("lockstep")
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
