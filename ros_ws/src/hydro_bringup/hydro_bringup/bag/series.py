"""A recorded run as the suite's per-step log: decode the loop's topics from a bag."""
from __future__ import annotations

import dataclasses
import hashlib
import json
import sys
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from hydro_bringup.steplog import LOGGED_TOPICS, StepLog
from .definitions import message_class
from .reader import Bag
from .errors import BagError


DIGEST_KEY = "hydro_scenario_digest"
DURATION_KEY = "hydro_duration"         # s: the run's duration (the scenario's, or --duration)
SWAPS_KEY = "hydro_swaps"               # the planned swaps, 't:node;t:node' [s]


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
    custom = bag.custom_data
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


def _embedded_scenario(bag: Bag):
    """
    Return the scenario the bag carries as text (`scenario_files`), None if it carries none.

    A scenario that loads to other values than the recorded digest (the code reads the same file
    differently now) is used with a warning: the text is what the run was started with.
    """
    import yaml

    from hydro_plant.parameters import ParameterError
    from hydro_plant.scenario_files import rebuild

    files = bag.embedded
    if not files:
        return None
    name = Path(str(bag.custom_data.get("hydro_scenario") or "recorded")).stem
    try:
        scenario = rebuild(files, name)
    except (ParameterError, yaml.YAMLError) as exc:
        raise BagError(f"'{bag.path}' carries a scenario that does not load here: {exc}; give "
                       f"--scenario") from None
    recorded = bag.custom_data.get(DIGEST_KEY)
    if recorded is not None and recorded != scenario_digest(scenario):
        print(f"warning: the scenario '{bag.path}' carries loads to other values here than when "
              "it was recorded (its digest differs); using it as it loads now", file=sys.stderr)
    return scenario


def scenario_of(bag: Bag, override: str | None = None, force: bool = False):
    """
    Return the scenario a bag was recorded with, or `override`.

    The bag's own embedded scenario and parameter files first (a bag copied anywhere); for a bag
    without them (recorded before they were stored), the scenario file its custom_data names,
    which must still be what the run used (`_check_digest`, unless `force`).
    """
    from hydro_plant.scenario import resolve

    if override is None:
        embedded = _embedded_scenario(bag)
        if embedded is not None:
            return embedded
    ref = override or bag.custom_data.get("hydro_scenario")
    if not ref:
        raise BagError(f"'{bag.path}' does not say which scenario it ran (no embedded scenario, "
                       f"no hydro_scenario in custom_data); give --scenario")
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


def has_truth(bag: Bag) -> bool:
    """Whether the bag has the simulation's truth topic (a real keel's recording has none)."""
    return any(t.name.endswith("/truth") for t in bag.topics.values())


def step_log(bag: Bag, scenario, require_truth: bool = True) -> StepLog:
    """
    Decode every loop topic of the bag into a StepLog (namespaces stripped, resends merged).

    With `require_truth`, BagError for a bag without truth messages; without, it needs the
    measurements (joint_states).
    """
    if require_truth and not has_truth(bag):
        raise BagError(
            f"'{bag.path}' has no truth topic: it is not a recording of the hydro suite")
    log = StepLog(scenario.control_period, scenario.axes)
    for topic, msg in _decoded(bag, LOGGED_TOPICS):
        log.add(topic, msg)
    if require_truth and not log.truth:
        raise BagError(f"'{bag.path}' holds no truth messages")
    if not log.measured:
        raise BagError(f"'{bag.path}' holds no joint_states measurements")
    return log


def load_run(path: str, scenario_override: str | None = None, force: bool = False,
             require_truth: bool = True):
    """(bag, scenario, StepLog) of a recorded run; BagError for anything that is not one."""
    from .reader import open_bag, require_intact

    bag = require_intact(open_bag(path))
    scenario = scenario_of(bag, scenario_override, force=force)
    return bag, scenario, step_log(bag, scenario, require_truth)


SIGNAL_TOPICS = ("joint_states", "pressure_a", "pressure_b", "valve_flow", "valve_command", "heel")


def _control_period(bag: Bag) -> float:
    """Return the control period [s] from the joint_states stamps (a bag without a scenario)."""
    from hydro_ros import ros_interface as ri

    stamps = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
              for topic, m in _decoded(bag, (ri.JOINT_STATES,))]
    steps = np.diff(np.unique(np.round(np.array(stamps), 9)))
    if steps.size == 0:
        raise BagError(f"'{bag.path}' holds fewer than two joint_states messages")
    return float(np.median(steps))


def joint_recordings(bag: Bag, joint_names: list[str], atmospheric_pressures: list[float],
                     control_period: float | None = None) -> list:
    """
    Return one `identification.JointRecording` per joint of a bag's measurements (never truth).

    The measured angle, speed (joint_states), chamber pressures (absolute, made gauge with each
    joint's `atmospheric_pressures`), spool (valve_flow z), valve command and the IMU's heel, at
    every step that has them all (the heel 0 in a bag without a heel topic); a step a topic
    lost is left out (identification cuts the series there). BagError when a topic is missing.
    """
    from hydro_ros import ros_interface as ri
    from hydro_plant.identification.joint import JointRecording

    period = control_period or _control_period(bag)
    n = len(joint_names)
    index = {name: j for j, name in enumerate(joint_names)}
    joints: dict[int, list] = {}
    per_joint = {t: {} for t in (ri.PRESSURE_A, ri.PRESSURE_B, ri.VALVE_FLOW)}
    command: dict[int, list] = {}
    heel: dict[int, float] = {}
    for topic, msg in _decoded(bag, SIGNAL_TOPICS):
        k = ri.step_of_stamp(msg.header.stamp, period)
        if topic == ri.JOINT_STATES:
            joints[k] = ri.joints_values(msg, n)
        elif topic == ri.VALVE_COMMAND:
            command.setdefault(k, ri.joints_values(msg, n)[2])
        elif topic == ri.HEEL:
            heel[k] = ri.heel_of(msg)
        else:
            j = index.get(msg.header.frame_id, 0 if n == 1 else None)
            if j is None:
                continue
            value = (msg.vector.z if topic == ri.VALVE_FLOW
                     else msg.fluid_pressure - atmospheric_pressures[j])
            per_joint[topic].setdefault(k, [np.nan] * n)[j] = value
    missing = [t for t, have in ((ri.JOINT_STATES, joints), (ri.VALVE_COMMAND, command),
                                 *per_joint.items()) if not have]
    if missing:
        raise BagError(f"'{bag.path}' has no {', '.join(missing)} messages: identification needs "
                       "the measured angle, speed, both pressures, the spool and the valve "
                       "command")
    steps = set(joints) & set(command) & set(per_joint[ri.PRESSURE_A]) & set(
        per_joint[ri.PRESSURE_B]) & set(per_joint[ri.VALVE_FLOW])
    steps = sorted(steps & set(heel) if heel else steps)      # the heel where it was recorded
    out = []
    for j in range(n):
        rows = [(k * period, joints[k][0][j], joints[k][1][j], per_joint[ri.PRESSURE_A][k][j],
                 per_joint[ri.PRESSURE_B][k][j], per_joint[ri.VALVE_FLOW][k][j], command[k][j],
                 heel.get(k, 0.0)) for k in steps]
        out.append(JointRecording(*np.array(rows, dtype=float).reshape(-1, 8).T))
    return out


def recorded_duration(bag: Bag, scenario) -> float:
    """Return the duration [s] the run was launched for (custom data; else the scenario's)."""
    try:
        return float(bag.custom_data[DURATION_KEY])
    except (KeyError, ValueError):
        return float(scenario.duration)


def recorded_changes(bag: Bag, scenario) -> list:
    """
    Return what was changed while the recorded run went (hydro_bringup.changes.Change list).

    From the bag's /parameter_events (each change's step: the one after the newest
    joint_states the recorder had taken by then), the live view's record of its writes and
    the planned swaps in the custom data.
    """
    from rcl_interfaces.msg import ParameterEvent
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import String

    from hydro_ros import ros_interface as ri

    from hydro_bringup.changes import LIVE_CHANGES, attribute, parameter_changes
    from hydro_ros.raw_messages import stamp_step_of_cdr
    from hydro_ros.roster import OBSERVER_NODES

    period = scenario.control_period
    topics = {t.name for t in bag.topics.values()
              if t.name in ("/parameter_events", LIVE_CHANGES)
              or t.name.rsplit("/", 1)[-1] == ri.JOINT_STATES}
    events, claims, step = [], [], -1
    for m in bag.messages(topics):
        if m.topic == "/parameter_events":
            events += parameter_changes(deserialize_message(m.data, ParameterEvent), step + 1)
        elif m.topic == LIVE_CHANGES:
            claims.append(json.loads(deserialize_message(m.data, String).data))
        else:
            step = max(step, stamp_step_of_cdr(m.data, period))
    custom = bag.custom_data
    scheduled = []
    for item in filter(None, custom.get(SWAPS_KEY, "").split(";")):
        t, _, name = item.partition(":")
        scheduled.append((int(round(float(t) / period)), name))
    observer = OBSERVER_NODES.get(custom.get("hydro_observer", "nec"), "nec_observer")
    # a planned swap after the recording's end did not happen in it
    return attribute(events, claims, [(k, n) for k, n in scheduled if k <= step], {}, observer)


def recording_notes(bag: Bag, scenario, log: StepLog) -> tuple[dict, list[str]]:
    """
    Return what `evaluate` and `plot` say of a recording beside its figures: (JSON, lines).

    Its steps (`loop_steps`) against those of the run it was launched for (a recording that ends
    early says so), and what was changed while the run went (`recorded_changes`).
    """
    from hydro_bringup.changes import SCHEDULED, headline, lines
    from hydro_bringup.steplog import loop_steps

    period = scenario.control_period
    duration = recorded_duration(bag, scenario)
    expected = loop_steps(duration, period)
    changes = recorded_changes(bag, scenario)
    out = []
    if log.steps < expected:
        out.append(f"the recording ends early: at step {log.steps} (t = {log.steps * period:g} "
                   f"s) of the run's {expected} ({duration:g} s); the figures cover the "
                   "recorded part only")
    asked = [c for c in changes if c.by != SCHEDULED]
    if asked:
        out.append(headline(asked))
    out += lines(changes, period)
    return {"steps": log.steps, "run_steps": expected, "recording_complete":
            log.steps >= expected, "changed_while_running": bool(asked),
            "changes": [c.as_dict() for c in changes]}, out
