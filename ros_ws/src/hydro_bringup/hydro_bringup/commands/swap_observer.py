r"""
Switch the active observer of a running loop.

Sets the controller's parameters `swap_at` (with --at) and `active_observer` through its
standard set_parameters service; the controller activates TARGET (a lifecycle observer
node that has been shadowing as standby) and deactivates the previous one at a step
boundary: the next step, or the step of sim time --at. TARGET is an observer as
`hydro launch --observer` names it (nec, bilinear: the nodes nec_observer,
bilinear_observer) or any observer node offering the `estimate` topic, e.g. one started
while the loop runs:
  ros2 run hydro_observer nec_observer --ros-args -r __node:=nec_fast -p autostart:=inactive \
      -p design:=bandwidth -p observer_bandwidth:=40.0 -p scenario:=demo
"""
from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("target", metavar="TARGET", type=observer_node,
                   help="observer to activate: nec, bilinear (as in hydro launch --observer) "
                        "or an observer node name (e.g. bilinear_observer, or one started by "
                        "hand)")
    p.add_argument("--at", type=float, metavar="S",
                   help="sim time of the switch [s] (default: the next step)")
    p.add_argument("--controller", default="/nec_controller", metavar="NODE",
                   help="controller node (default /nec_controller)")
    p.add_argument("--timeout", type=float, default=10.0, metavar="S",
                   help="wait this long [s] for the controller to answer, and for it to know "
                        "TARGET by name if discovery is still naming it (default 10)")


def observer_node(target: str) -> str:
    """
    Return the node of TARGET.

    Nec and bilinear are the suite's observer nodes; a name is itself.
    """
    from hydro_bringup.launch.run import OBSERVER_NODES

    return OBSERVER_NODES.get(target, target)


def run(args: argparse.Namespace) -> int:
    import time

    import rclpy
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    from hydro_bringup.errors import UserError
    from hydro_ros.publisher_guard import UNKNOWN_NODE

    rclpy.init(args=["hydro_swap_observer"])
    node = rclpy.create_node("hydro_swap_observer")
    try:
        client = node.create_client(SetParameters, f"{args.controller.rstrip('/')}/set_parameters")
        if not client.wait_for_service(timeout_sec=args.timeout):
            raise UserError(f"no controller {args.controller} answers within {args.timeout:g} s")
        params = [Parameter("swap_at", value=float(args.at) if args.at is not None else -1.0),
                  Parameter("active_observer", value=args.target)]
        request = SetParameters.Request(parameters=[p.to_parameter_msg() for p in params])
        deadline = time.monotonic() + args.timeout
        while True:
            future = client.call_async(request)
            while not future.done() and time.monotonic() < deadline:
                rclpy.spin_once(node, timeout_sec=0.05)
            if not future.done():
                raise UserError(f"{args.controller} did not answer")
            refused = [r.reason for r in future.result().results if not r.successful]
            # a publisher the controller's graph has not named yet (discovery under way): ask
            # again until the timeout rather than refuse a node that is starting
            if refused and UNKNOWN_NODE in refused[0] and time.monotonic() < deadline:
                time.sleep(0.2)
                continue
            break
        if refused:
            raise UserError(f"swap refused: {refused[0]}")
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    when = f"at t = {args.at:g} s" if args.at is not None else "at the next step"
    print(f"{args.controller}: active observer -> {args.target} {when}")
    return 0
