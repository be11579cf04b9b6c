"""The stray-publisher guard's rule, without ROS (the plant's stepping under it: test_lockstep)."""
from __future__ import annotations

import json

from hydro_ros.publisher_guard import UNKNOWN_NODE, Publisher, PublisherGuard, foreign, qualified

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
    now = [100.0]
    lenient = PublisherGuard({CMD: {"/nec_controller"}}, unknown_grace=1.0, clock=lambda: now[0])
    assert not lenient.check(CMD, [unknown])
    now[0] += 0.9
    assert not lenient.check(CMD, [unknown])
    now[0] += 0.2
    assert lenient.check(CMD, [unknown])            # unknown for longer than the grace
