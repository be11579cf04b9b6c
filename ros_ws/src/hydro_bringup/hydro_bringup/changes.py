"""
What was changed while a run went: the run's record of live parameter changes and swaps.

One list, the same for `hydro launch` (from what its monitor received) and for a bag (`hydro
evaluate`, `hydro plot`, from what the recorder received): each change with the loop step it
came at, the node, the parameter, the old and the new value and who asked:
  - `live view`: a write through the live view (Foxglove), which publishes each write it made
    on /live_view/parameter_changes (with the value before);
  - `service`: any other write through the node's parameter services (`ros2 param set`,
    `hydro swap-observer`), seen on /parameter_events;
  - `scheduled`: a swap of `--swap` (the controller's `swap_schedule`), which changes no
    parameter.
The step of a parameter change is the first loop step after the node announced it (on
/parameter_events): the step after the newest one the launcher (or, in a bag, the recorder) had
when the event came; the node uses the new value from about that step on.
Imports no ROS (a ParameterEvent is read by its fields).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

from hydro_ros.parameter_values import native_value

CONTROLLER = "/nec_controller"
SWAP_PARAMETER = "active_observer"
SCHEDULED, SERVICE, LIVE_VIEW = "scheduled", "service", "live view"
# the live view's record of the writes it made (JSON: node, name, old, new, wall_ns)
LIVE_CHANGES = "/live_view/parameter_changes"
# the parameters the suite's nodes set themselves, never asked for
IGNORED = {"use_sim_time"}


@dataclass
class Change:
    """One change made while the run went."""

    step: int
    node: str           # fully qualified
    name: str
    old: object         # None: not known
    new: object
    by: str             # SCHEDULED, SERVICE or LIVE_VIEW

    def as_dict(self) -> dict:
        return asdict(self)


def attribute(events: list[dict], claims: list[dict], scheduled: list[tuple[int, str]],
              initial: dict, observer: str) -> list[Change]:
    """
    Return the run's changes in step order.

    `events`: {step, node, name, new} of each changed parameter /parameter_events announced;
    `claims`: {node, name, old, new} of each write the live view says it made; `scheduled`:
    (step, observer node) of the planned swaps; `initial`: {(node, name): value} known before
    the run (may be empty); `observer`: the observer node active at the start.
    """
    unclaimed = list(claims)
    known = dict(initial)
    active = observer
    out: list[Change] = []
    swaps = sorted(scheduled)
    for event in sorted(events, key=lambda e: e["step"]):
        while swaps and swaps[0][0] <= event["step"]:
            active = _scheduled(out, swaps.pop(0), active)
        key = (event["node"], event["name"])
        if event["name"] in IGNORED:
            continue
        claim = next((c for c in unclaimed if (c["node"], c["name"]) == key
                      and c["new"] == event["new"]), None)
        old = known.get(key)
        if key == (CONTROLLER, SWAP_PARAMETER):
            old = active
            active = event["new"]
        if claim is not None:
            unclaimed.remove(claim)
            old = claim["old"] if claim["old"] is not None else old
        out.append(Change(event["step"], event["node"], event["name"], old, event["new"],
                          LIVE_VIEW if claim is not None else SERVICE))
        known[key] = event["new"]
    while swaps:
        active = _scheduled(out, swaps.pop(0), active)
    return out


def _scheduled(out: list[Change], swap: tuple[int, str], active: str) -> str:
    """Append a planned swap that changes the observer; return the active one after it."""
    step, target = swap
    if target != active:
        out.append(Change(step, CONTROLLER, SWAP_PARAMETER, active, target, SCHEDULED))
    return target


def lines(changes: list[Change], period: float) -> list[str]:
    """Return one printed line per change: step, sim time, node.parameter, old -> new, by."""
    return [f"  step {c.step} (t = {c.step * period:.3f} s): {c.node}.{c.name} "
            f"{_shown(c.old)} -> {_shown(c.new)} ({c.by})" for c in changes]


def _shown(value) -> str:
    return "?" if value is None else f"{value:g}" if isinstance(value, float) else str(value)


def headline(changes: list[Change]) -> str:
    """Return the line that says a run's figures come from a run changed while it went."""
    return (f"changed while running: {len(changes)} change(s) asked for during the run (below); "
            "the figures are of the run as changed, not as configured")


def relabel_swap(event: str, changes: list[Change]) -> str:
    """
    Return the controller's swap event ("step k (t = ...): a -> b (scheduled swap)"), who asked.

    The controller calls every planned swap "scheduled swap", one planned through
    `active_observer` too; the record knows who asked for the swap to that observer.
    """
    if not event.endswith("(scheduled swap)"):
        return event
    target = event.rsplit(" -> ", 1)[-1].rsplit(" (", 1)[0]
    asked = [c for c in changes if c.name == SWAP_PARAMETER and c.new == target]
    if not asked or asked[-1].by == SCHEDULED:
        return event
    return event[: -len("(scheduled swap)")] + f"(swap asked by {asked[-1].by})"


def parameter_changes(event, step: int) -> list[dict]:
    """Return {step, node, name, new} of each parameter a ParameterEvent says was changed."""
    return [{"step": step, "node": event.node, "name": p.name, "new": native_value(p.value)}
            for p in event.changed_parameters]
