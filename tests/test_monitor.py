"""The launcher's monitor: at the end it waits for a truth sample lost on the wire.

A reliable stream resends a lost sample only when its writer's next heartbeat is answered
(Fast DDS: every 3 s), and a lockstep loop whose controller already had that step goes on
without it (issue 20: one lockstep link-break run in seven had NaN figures; the monitor's
subscriptions are now KEEP_ALL so the later samples held behind the lost one are not dropped).
Here the end of the run: the monitor waits for what is missing, up to its repair timeout, then
counts what never came. No DDS: a stand-in executor feeds the monitor's callback the CDR bytes
a subscription would hand it.
"""
from __future__ import annotations

import time

import pytest

pytest.importorskip("rclpy")

from rclpy.serialization import serialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from hydro_bringup.launch.run import RawMonitor, spin_to_end  # noqa: E402
from hydro_ros import ros_interface as ri  # noqa: E402

PERIOD = 1e-3


class FakeNode:
    """Takes the monitor's subscriptions; `deliver` calls the one of a topic."""

    def __init__(self) -> None:
        self.callbacks: dict[str, object] = {}

    def create_subscription(self, kind, topic, callback, qos, raw=False):
        self.callbacks[topic] = callback

    def truth(self, step: int) -> None:
        msg = JointState()
        msg.header.stamp = ri.stamp_of_step(step, PERIOD)
        self.callbacks[ri.TRUTH](serialize_message(msg))


class Wire:
    """An executor whose spins deliver steps in a given order, one per spin, then nothing."""

    def __init__(self, node: FakeNode, order: list[int], hold_back: dict[int, int] | None = None):
        self.node, self.order, self.spins = node, list(order), 0
        self.hold_back = dict(hold_back or {})      # step -> spin at which it is delivered

    def spin_once(self, timeout_sec: float) -> None:
        self.spins += 1
        for step, spin in list(self.hold_back.items()):
            if self.spins >= spin:
                self.node.truth(step)
                del self.hold_back[step]
        if self.order:
            self.node.truth(self.order.pop(0))
        else:
            time.sleep(timeout_sec)


def monitor_and_wire(steps: int, lost: int, repaired_at_spin: int | None):
    node = FakeNode()
    monitor = RawMonitor(node, PERIOD, {ri.TRUTH: JointState})
    order = [k for k in range(steps + 1) if k != lost]
    hold = {lost: repaired_at_spin} if repaired_at_spin is not None else {}
    return monitor, Wire(node, order, hold)


def run(monitor, wire, steps: int, repair_timeout: float) -> float:
    started = time.monotonic()
    spin_to_end(wire, monitor, steps, stall_timeout=60.0, each_spin=lambda: None,
                stalled=str, repair_timeout=repair_timeout)
    return time.monotonic() - started


def test_the_monitor_waits_past_its_settle_for_a_lost_truth_sample():
    steps = 50
    # the lost step comes ~2.5 s after the loop's end (at 50 ms a spin): after the 1.5 s settle
    monitor, wire = monitor_and_wire(steps, lost=20, repaired_at_spin=steps + 50)
    wall = run(monitor, wire, steps, repair_timeout=10.0)
    assert monitor.unseen_truth(steps) == 0
    assert wall > 1.5 + 0.5, wall                    # it came after the 1.5 s settle
    assert wall < 1.5 + 2.5 + 2.0, wall              # and the wait ended when it came


def test_the_monitor_gives_up_after_its_repair_timeout_and_counts_the_step_unseen():
    steps = 50
    monitor, wire = monitor_and_wire(steps, lost=7, repaired_at_spin=None)
    wall = run(monitor, wire, steps, repair_timeout=0.4)
    assert monitor.unseen_truth(steps) == 1
    assert 1.5 + 0.4 <= wall < 1.5 + 0.4 + 2.0, wall


def test_a_run_with_every_truth_ends_after_the_settle_alone():
    steps = 30
    monitor, wire = monitor_and_wire(steps, lost=-1, repaired_at_spin=None)
    wall = run(monitor, wire, steps, repair_timeout=10.0)
    assert monitor.unseen_truth(steps) == 0
    assert wall < 1.5 + 2.0, wall


def test_the_monitor_waits_for_a_topic_whose_tail_is_still_held_back():
    """Every truth came, but the commands' last 300 steps come 2.5 s after the loop's end."""
    steps = 400
    node = FakeNode()
    monitor = RawMonitor(node, PERIOD, {ri.TRUTH: JointState, ri.VALVE_COMMAND: JointState})
    command = JointState()

    def deliver_commands(first: int, last: int) -> None:
        for k in range(first, last):
            command.header.stamp = ri.stamp_of_step(k, PERIOD)
            node.callbacks[ri.VALVE_COMMAND](serialize_message(command))

    class Held(Wire):
        def spin_once(self, timeout_sec: float) -> None:
            super().spin_once(timeout_sec)
            if self.spins == 1:
                deliver_commands(0, steps - 300)
            if self.spins == steps + 1 + 50:          # ~2.5 s after the last truth
                deliver_commands(steps - 300, steps)

    wire = Held(node, list(range(steps + 1)))
    started = time.monotonic()
    spin_to_end(wire, monitor, steps, stall_timeout=60.0, each_spin=lambda: None, stalled=str)
    wall = time.monotonic() - started
    assert monitor.behind(steps) == [] and monitor.newest[ri.VALVE_COMMAND] == steps - 1
    assert 1.5 + 0.5 < wall < 1.5 + 2.5 + 2.0, wall


def diagnostics(*names: str):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    return DiagnosticArray(status=[DiagnosticStatus(name=n) for n in names])


@pytest.mark.parametrize("reporting, settle", [
    (("hydro_plant: plant", "hydro_controller: nec_controller"), (0.2, 1.0)),
    (("hydro_plant: plant",), (1.5, 2.5)),          # the controller died: no more reports
])
def test_the_end_waits_for_a_diagnostics_round_from_every_node_and_no_longer(reporting, settle):
    """The figures read the nodes' last diagnostics (1 Hz): a round after the end, at most 1.5 s."""
    steps = 30
    node = FakeNode()
    monitor = RawMonitor(node, PERIOD, {ri.TRUTH: JointState})
    node.callbacks[ri.DIAGNOSTICS](diagnostics("hydro_plant: plant",
                                               "hydro_controller: nec_controller"))

    class Reporting(Wire):
        def spin_once(self, timeout_sec: float) -> None:
            super().spin_once(timeout_sec)
            if self.spins == steps + 1 + 8:             # ~0.4 s after the last truth
                node.callbacks[ri.DIAGNOSTICS](diagnostics(*reporting))

    wire = Reporting(node, list(range(steps + 1)))
    started = time.monotonic()
    loop = spin_to_end(wire, monitor, steps, stall_timeout=60.0, each_spin=lambda: None,
                       stalled=str)
    after = time.monotonic() - started - loop          # the wall time from the last truth
    assert settle[0] <= after < settle[1], after
