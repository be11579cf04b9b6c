"""A recorded run as the suite's per-step log: decode the loop's topics from a bag."""
from __future__ import annotations

from typing import Iterator

from ..steplog import LOGGED_TOPICS, StepLog
from .definitions import message_class
from .reader import Bag
from .writer import BagError


def scenario_of(bag: Bag, override: str | None = None):
    """The scenario a bag was recorded with (its custom_data), or `override`."""
    from hydro_plant.scenario import resolve

    ref = override
    if ref is None:
        custom = (bag.metadata or {}).get("rosbag2_bagfile_information", {}).get("custom_data") or {}
        ref = custom.get("hydro_scenario")
    if not ref:
        raise BagError(f"'{bag.path}' does not say which scenario it ran (no hydro_scenario in custom_data); "
                       f"give --scenario")
    return resolve(ref)


def _decoded(bag: Bag, topics) -> Iterator[tuple[str, object]]:
    """(relative topic, message) of every message on a topic whose last name part is in
    `topics` (namespaces stripped), in log-time order; BagError for a payload that does not decode."""
    from rclpy.serialization import deserialize_message

    wanted = {t.name: t for t in bag.topics.values() if t.name.rsplit("/", 1)[-1] in topics}
    classes = {name: message_class(t.type) for name, t in wanted.items()}
    for m in bag.messages(set(wanted)):
        cls = classes[m.topic]
        if cls is None:
            continue
        try:
            msg = deserialize_message(m.data, cls)
        except Exception as exc:  # a corrupt payload: say where, never a traceback
            raise BagError(f"cannot decode a {m.topic} message at {m.log_time} ns: {exc}") from None
        yield m.topic.rsplit("/", 1)[-1], msg


def step_log(bag: Bag, scenario) -> StepLog:
    """Decode every loop topic of the bag into a StepLog (namespaces stripped, resends merged)."""
    if not any(t.name.endswith("/truth") for t in bag.topics.values()):
        raise BagError(f"'{bag.path}' has no truth topic: it is not a recording of the hydro suite")
    log = StepLog(scenario.control_period, scenario.axes)
    for topic, msg in _decoded(bag, LOGGED_TOPICS):
        log.add(topic, msg)
    if not log.truth:
        raise BagError(f"'{bag.path}' holds no truth messages")
    return log


def load_run(path: str, scenario_override: str | None = None):
    """(bag, scenario, StepLog) of a recorded run; BagError for anything that is not one."""
    from .reader import open_bag, require_intact

    bag = require_intact(open_bag(path))
    scenario = scenario_of(bag, scenario_override)
    return bag, scenario, step_log(bag, scenario)
