"""
The suite's nodes, in one table: who they are, where they live, what they publish.

Every part that names the suite's nodes reads this: the launcher (which processes to start, the
--compose names), the container (which class an executable is), the domain check and the
stray-publisher guards (which node may publish a loop topic), the live view. ROS-free.
"""
from __future__ import annotations

from dataclasses import dataclass

# the loop's topics (types and fields: ros_interface, docs/nodes.md)
JOINT_STATES = "joint_states"
PRESSURE_A = "pressure_a"
PRESSURE_B = "pressure_b"
VALVE_FLOW = "valve_flow"
HEEL = "heel"
TRUTH = "truth"
VALVE_COMMAND = "valve_command"
ESTIMATE = "estimate"
REFERENCE = "reference"
CLOCK = "/clock"


@dataclass(frozen=True)
class SuiteNode:
    """One node of the suite."""

    name: str                      # its node name
    package: str                   # ros2 run PACKAGE EXECUTABLE
    executable: str
    entry: str                     # module:class of the node
    aliases: tuple[str, ...]       # its names in `hydro launch --compose`
    publishes: tuple[str, ...]     # the loop topics it is the one publisher of
    observer: str = ""             # an observer: its kind (nec | bilinear)


SUITE = (
    SuiteNode("plant", "hydro_plant", "plant_node", "hydro_plant.plant_node:PlantNode",
              ("plant",), (JOINT_STATES, HEEL, TRUTH, PRESSURE_A, PRESSURE_B, VALVE_FLOW, CLOCK)),
    SuiteNode("trajectory_node", "hydro_controller", "trajectory_node",
              "hydro_controller.trajectory_node:TrajectoryNode", ("trajectory",), (REFERENCE,)),
    SuiteNode("nec_observer", "hydro_observer", "nec_observer",
              "hydro_observer.observer_node:NECObserverNode", ("nec", "observers"), (),
              observer="nec"),
    SuiteNode("bilinear_observer", "hydro_observer", "bilinear_observer",
              "hydro_observer.observer_node:BilinearObserverNode", ("bilinear", "observers"), (),
              observer="bilinear"),
    SuiteNode("nec_controller", "hydro_controller", "nec_controller",
              "hydro_controller.controller_node:ControllerNode", ("controller",),
              (VALVE_COMMAND,)),
    SuiteNode("fault_injector", "hydro_bringup", "fault_injector",
              "hydro_bringup.launch.fault_injector:FaultInjector", ("faults",), ()),
)
NAMES = tuple(n.name for n in SUITE)
OBSERVER_NODES = {n.observer: n.name for n in SUITE if n.observer}    # kind -> node name
# who publishes each loop topic (node names, resolved in the consumer's namespace); None: any
# node, each name once (the estimate: any observer may be swapped in). The stray-publisher
# guard (ros_interface.GraphGuard) takes every other publisher as foreign.
PUBLISHER_OF: dict[str, str | None] = {**{t: n.name for n in SUITE for t in n.publishes},
                                       ESTIMATE: None}


def compose_aliases() -> dict[str, list[str]]:
    """Return every --compose name -> the node names it stands for."""
    out: dict[str, list[str]] = {}
    for node in SUITE:
        for alias in node.aliases:
            out.setdefault(alias, []).append(node.name)
    return out


def entry_points() -> dict[tuple[str, str], str]:
    """Return (package, executable) -> module:class of every node of the suite."""
    return {(n.package, n.executable): n.entry for n in SUITE}
