"""A recorded run as the suite's per-step log: decode the loop's topics from a bag."""
from __future__ import annotations

import dataclasses
import hashlib
import json
import sys
from typing import Any, Iterator

from ..steplog import LOGGED_TOPICS, StepLog
from .definitions import message_class
from .reader import Bag
from .writer import BagError


DIGEST_KEY = "hydro_scenario_digest"


def _canonical(value: Any) -> Any:
    """
    Return `value` as plain JSON data, the same for the same content.

    Dataclasses by field, mappings sorted, floats exactly.
    """
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _canonical(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): _canonical(v) for k, v in sorted(value.items(), key=lambda kv: str(kv[0]))}
    if isinstance(value, (list, tuple)):
        return [_canonical(v) for v in value]
    if hasattr(value, "tolist"):                  # numpy arrays and scalars
        return _canonical(value.tolist())
    if isinstance(value, float):
        return repr(value)
    if value is None or isinstance(value, (bool, int, str)):
        return value
    return repr(value)


def scenario_digest(scenario) -> str:
    """
    sha256 of what a scenario is, as loaded.

    Every value of it and of its parameter set (or arm set and drives), not its name or path, nor
    the file's comments or layout. The launcher records it in a bag's custom_data (`DIGEST_KEY`);
    evaluate and plot compare it.
    """
    content = _canonical(scenario)
    for key in ("name", "source"):
        content.pop(key, None)
    if content.get("plant") is None:       # no design_params: the digest of before the key
        content.pop("plant", None)
    return "sha256:" + hashlib.sha256(json.dumps(content, sort_keys=True).encode()).hexdigest()


def _check_digest(bag: Bag, scenario, ref: str, force: bool) -> None:
    """
    Refuse (BagError) to judge a run against a scenario file that changed since it was recorded.

    With `force`, or for a bag recorded before digests, warn and go on.
    """
    custom = (bag.metadata or {}).get("rosbag2_bagfile_information", {}).get("custom_data") or {}
    recorded = custom.get(DIGEST_KEY)
    if recorded is None:
        print(f"warning: '{bag.path}' was recorded without a scenario digest; cannot check that "
              f"{ref} is what it ran with", file=sys.stderr)
    elif recorded != scenario_digest(scenario):
        if not force:
            raise BagError(f"scenario {ref} has changed since '{bag.path}' was recorded (its "
                           f"digest differs); restore it, give --scenario, or --force to judge "
                           f"the run against it as it is now")
        print(f"warning: scenario {ref} has changed since '{bag.path}' was recorded; using it as "
              f"it is now (--force)", file=sys.stderr)


def scenario_of(bag: Bag, override: str | None = None, force: bool = False):
    """
    Return the scenario a bag was recorded with (its custom_data), or `override`.

    The recorded scenario must still be what the run used (`_check_digest`, unless `force`).
    """
    from hydro_plant.scenario import resolve

    ref = override
    if ref is None:
        custom = ((bag.metadata or {}).get("rosbag2_bagfile_information", {}).get("custom_data")
                  or {})
        ref = custom.get("hydro_scenario")
    if not ref:
        raise BagError(f"'{bag.path}' does not say which scenario it ran (no hydro_scenario in "
                       f"custom_data); give --scenario")
    scenario = resolve(ref)
    if override is None:
        _check_digest(bag, scenario, ref, force)
    return scenario


def _decoded(bag: Bag, topics) -> Iterator[tuple[str, object]]:
    """
    Yield (relative topic, message) of every message on a topic whose last name is in `topics`.

    Namespaces stripped, in log-time order; BagError for a payload that does not decode.
    """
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
            raise BagError(
                f"cannot decode a {m.topic} message at {m.log_time} ns: {exc}") from None
        yield m.topic.rsplit("/", 1)[-1], msg


def step_log(bag: Bag, scenario) -> StepLog:
    """Decode every loop topic of the bag into a StepLog (namespaces stripped, resends merged)."""
    if not any(t.name.endswith("/truth") for t in bag.topics.values()):
        raise BagError(
            f"'{bag.path}' has no truth topic: it is not a recording of the hydro suite")
    log = StepLog(scenario.control_period, scenario.axes)
    for topic, msg in _decoded(bag, LOGGED_TOPICS):
        log.add(topic, msg)
    if not log.truth:
        raise BagError(f"'{bag.path}' holds no truth messages")
    return log


def load_run(path: str, scenario_override: str | None = None, force: bool = False):
    """(bag, scenario, StepLog) of a recorded run; BagError for anything that is not one."""
    from .reader import open_bag, require_intact

    bag = require_intact(open_bag(path))
    scenario = scenario_of(bag, scenario_override, force=force)
    return bag, scenario, step_log(bag, scenario)
