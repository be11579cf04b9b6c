"""
Switching observers through their lifecycle services (the controller's side of a swap).

`supervision.ObserverSupervisor` decides when and to whom (a swap, a failover, a recovery:
a `supervision.Switch`); this carries a switch out on the ROS graph: the new observer is
activated through its `change_state` service, the previous one deactivated, and the new
one's answer to its activation starts its grace before a failover.
"""
from __future__ import annotations

import time

from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState

from .supervision import ObserverSupervisor, Switch


class ObserverSwitch:
    """The lifecycle clients of the observers a controller node supervises (created once)."""

    def __init__(self, node, supervisor: ObserverSupervisor) -> None:
        self.node, self.supervisor = node, supervisor
        self.clients: dict[str, object] = {}

    def know(self, names) -> None:
        """Create the clients of these observers in advance (the diagnostics timer calls it)."""
        for name in names:
            self._client(name)

    def execute(self, switch: Switch) -> None:
        """Activate the switch's new observer and deactivate the previous one."""
        self._change_state(switch.activate, Transition.TRANSITION_ACTIVATE)
        if switch.deactivate is not None:
            self._change_state(switch.deactivate, Transition.TRANSITION_DEACTIVATE)
        self.node.get_logger().warning(f"observer {switch.event}")

    def _client(self, name: str):
        client = self.clients.get(name)
        if client is None:
            ns = self.node.get_namespace().rstrip("/")
            client = self.node.create_client(ChangeState, f"{ns}/{name}/change_state")
            self.clients[name] = client
        return client

    def _change_state(self, name: str, transition: int) -> None:
        client = self._client(name)
        if not (client.service_is_ready() or client.wait_for_service(timeout_sec=0.2)):
            self.node.get_logger().warning(f"lifecycle service of '{name}' is not available")
            return
        future = client.call_async(ChangeState.Request(transition=Transition(id=transition)))
        if transition == Transition.TRANSITION_ACTIVATE:
            future.add_done_callback(lambda f, n=name: self._on_activated(n, f))

    def _on_activated(self, name: str, future) -> None:
        """Start the new observer's grace before a failover when it answers its activation."""
        try:
            if future.result().success:
                self.supervisor.activated(name, time.monotonic())
                self.node.get_logger().info(f"observer '{name}' confirmed its activation")
        except Exception as exc:   # a failed call: no answer to take
            self.node.get_logger().warning(f"activation of '{name}' not confirmed: {exc}")
