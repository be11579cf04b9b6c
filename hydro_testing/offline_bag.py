"""
A recorded suite run's bag, written offline: `hydro sim`'s closed loop through the bag writer.

A lockstep run over DDS equals `hydro sim` bit for bit (README), so the loop messages the
suite's nodes publish at step k can be built from `closed_loop.run` with the nodes' own
message builders (`hydro_ros.ros_interface`) and written with the recorder's writer, QoS
text, type hashes and custom data: the bag `hydro launch --record` writes, without DDS, each
loop message the recorded one to the byte (CDR as Fast DDS sends it, see `cdr`). It holds
each loop topic once per step, 0 to the final step (a recording also holds the
lockstep resends and the graph's own topics: /diagnostics, /rosout, /parameter_events,
lifecycle transition events), with log time = publish time = a time per step and message,
sequence = a per-topic count, as the recorder stamps them (docs/bags.md).
"""
from __future__ import annotations

import json
import time
from functools import lru_cache
from pathlib import Path

import numpy as np

# the loop topics in the order the lockstep publishes them at each step: the plant (the clock
# first), then the trajectory node (on the clock), the observer, the controller
LOOP_TOPICS = {"/clock": "rosgraph_msgs/msg/Clock",
               "/joint_states": "sensor_msgs/msg/JointState",
               "/pressure_a": "sensor_msgs/msg/FluidPressure",
               "/pressure_b": "sensor_msgs/msg/FluidPressure",
               "/valve_flow": "geometry_msgs/msg/Vector3Stamped",
               "/heel": "sensor_msgs/msg/Imu",
               "/truth": "sensor_msgs/msg/JointState",
               "/reference": "trajectory_msgs/msg/JointTrajectory",
               "/estimate": "sensor_msgs/msg/JointState",
               "/valve_command": "sensor_msgs/msg/JointState"}


@lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """Return the RIHS01 type hash of `pkg/msg/Type`, from its installed type description."""
    from hydro_bringup.bag.definitions import _share_dirs

    package, namespace, name = type_name.split("/")
    for share in _share_dirs():
        path = share / package / namespace / f"{name}.json"
        if path.is_file():
            hashes = json.loads(path.read_text())["type_hashes"]
            return next(h["hash_string"] for h in hashes if h["type_name"] == type_name)
    raise LookupError(f"no type description of {type_name}")


def discovered_qos_yaml() -> str:
    """Return the offered QoS the recorder writes for a loop publisher: what discovery reports."""
    from rclpy.duration import Infinite
    from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                           ReliabilityPolicy)

    from hydro_bringup.bag.definitions import qos_profiles_yaml

    # discovery carries reliability, durability and liveliness, not the history nor its depth
    offered = QoSProfile(history=HistoryPolicy.UNKNOWN, depth=0,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE, deadline=Infinite,
                         lifespan=Infinite, liveliness=LivelinessPolicy.AUTOMATIC,
                         liveliness_lease_duration=Infinite)
    return qos_profiles_yaml([offered])


@lru_cache(maxsize=None)
def _typestore():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def _type_name(msg) -> str:
    """Return `pkg/msg/Type` of an rclpy message."""
    return _plan(type(msg))[0]


@lru_cache(maxsize=None)
def _plan(kind: type) -> tuple[str, type, tuple[tuple[str, str], ...]]:
    """(`pkg/msg/Type`, its rosbags class, (field, how) for each field) of an rclpy message type."""
    name = f"{kind.__module__.split('.')[0]}/msg/{kind.__name__}"
    fields = []
    for field, spec in kind.get_fields_and_field_types().items():
        how = ("array" if spec.startswith(("sequence<double", "double[")) else
               "messages" if "/" in spec and (spec.startswith("sequence<") or spec.endswith("]"))
               else "message" if "/" in spec else "plain")
        fields.append((field, how))
    return name, _typestore().types[name], tuple(fields)


def _as_rosbags(msg):
    """Return an rclpy message as the rosbags message of the same type and values."""
    _, rosbags_type, fields = _plan(type(msg))
    values = {}
    for field, how in fields:
        v = getattr(msg, field)
        if how == "message":
            v = _as_rosbags(v)
        elif how == "messages":
            v = [_as_rosbags(x) for x in v]
        elif how == "array":
            v = np.asarray(v, dtype=np.float64)
        values[field] = v
    return rosbags_type(**values)


def cdr(msg) -> bytes:
    """
    Return an rclpy message as the CDR bytes the suite's publishers put on the wire.

    rosbags' serializer: zero padding and the exact length, as Fast DDS sends them (rclpy's
    `serialize_message` leaves the padding unset and can add 4 bytes at the end, which rosbags'
    reader refuses).
    """
    return bytes(_typestore().serialize_cdr(_as_rosbags(msg), _type_name(msg)))


def _step_messages(scenario, log: dict, measured: list, k: int, observer_node: str) -> list:
    """Return the loop messages of step k as the nodes build them, in LOOP_TOPICS' order."""
    from rosgraph_msgs.msg import Clock

    from hydro_controller.trajectory import joint_references
    from hydro_ros import ros_interface as ri

    names = scenario.joint_names
    n = len(names)
    stamp = ri.stamp_of_step(k, scenario.control_period)
    drives = scenario.truth.drives
    nan = [float("nan")] * (2 * n + 1)
    refs = [r.sample(k * scenario.control_period) for r in joint_references(scenario)]
    chamber = np.column_stack([log["pressure_a"][k], log["pressure_b"][k]]).ravel()
    per_joint = [(ri.fluid_pressure(stamp, m.pressure_a + d.atmospheric_pressure,
                                    d.pressure_noise ** 2, name),
                  ri.fluid_pressure(stamp, m.pressure_b + d.atmospheric_pressure,
                                    d.pressure_noise ** 2, name),
                  ri.valve_flow(stamp, m.flow_a, m.flow_b, m.spool, name))
                 for m, d, name in zip(measured, drives, names)]
    return [
        ("/clock", Clock(clock=stamp)),
        ("/joint_states", ri.joints_message(stamp, names, [m.angle for m in measured],
                                            [m.speed for m in measured],
                                            [m.motor_torque for m in measured])),
        *(("/pressure_a", a) for a, _, _ in per_joint),
        *(("/pressure_b", b) for _, b, _ in per_joint),
        *(("/valve_flow", f) for _, _, f in per_joint),
        ("/heel", ri.heel_imu(stamp, float(log["heel_measured"][k]), log["heel_orientation"][k])),
        ("/truth", ri.joints_message(
            stamp, names + [f"{j}_chamber_{c}" for j in names for c in "ab"] + [ri.TRUTH_HEEL],
            [*log["angle"][k], *chamber, log["heel"][k]], [*log["speed"][k], *nan],
            [*log["disturbance_true"][k], *nan])),
        ("/reference", ri.joints_reference(stamp, names, refs)),
        ("/estimate", ri.joints_message(stamp, names, log["angle_hat"][k], log["speed_hat"][k],
                                        log["disturbance_hat"][k], source=observer_node)),
        ("/valve_command", ri.joints_message(stamp, [f"{j}_valve" for j in names],
                                             [float("nan")] * n, [float("nan")] * n,
                                             log["valve_volts"][k], source=observer_node)),
    ]


def write_run_bag(directory: Path, scenario_name: str, duration: float,
                  controller: str = "nec", observer: str = "nec") -> dict[str, np.ndarray]:
    """
    Write the bag of `hydro launch --scenario S --duration D --record DIR` (lockstep), offline.

    Steps 0 to D / T inclusive, as the plant publishes its final state; returns the run's log
    of those steps (`closed_loop.run`'s, what `hydro launch --log` saves).
    """
    from hydro_bringup.bag.series import DIGEST_KEY, DURATION_KEY, SWAPS_KEY, scenario_digest
    from hydro_bringup.bag.metadata import Topic
    from hydro_bringup.bag.writer import BagWriter
    from hydro_bringup.launch.run import OBSERVER_NODES
    from hydro_controller.closed_loop import run
    from hydro_plant.plant import HydrostaticPlant
    from hydro_plant.scenario import resolve
    from hydro_plant.scenario_files import collect

    scenario = resolve(scenario_name)
    measured: list = []
    result = run(scenario, controller, observer, duration=duration + scenario.control_period,
                 on_step=lambda t, readings, heel, volts: measured.append(readings))
    log = dict(result.log)
    # the IMU's quaternion as the plant sends it: a fresh plant's heel sensor, step by step
    sensor = HydrostaticPlant.for_scenario(scenario).heel_sensor
    log["heel_orientation"] = [sensor.imu(float(h), sensor.noise_at(k))[1]
                               for k, h in enumerate(log["heel"])]
    writer = BagWriter(directory, custom_data={
        "hydro_scenario": scenario.source, DIGEST_KEY: scenario_digest(scenario),
        "hydro_mode": "lockstep", "hydro_observer": observer, "hydro_controller": controller,
        DURATION_KEY: f"{duration:g}", SWAPS_KEY: ""},
        embedded=collect(scenario.source))
    qos = discovered_qos_yaml()
    for name, type_name in LOOP_TOPICS.items():
        writer.add_topic(Topic(name=name, type=type_name, offered_qos_profiles=qos,
                               type_description_hash=type_hash(type_name)))
    sequence = dict.fromkeys(LOOP_TOPICS, 0)
    start = time.time_ns()
    period_ns = int(round(scenario.control_period * 1e9))
    for k, readings in enumerate(measured):
        for i, (topic, msg) in enumerate(_step_messages(scenario, log, readings, k,
                                                        OBSERVER_NODES[observer])):
            sequence[topic] += 1
            taken = start + k * period_ns + 1000 * i          # 1 us apart within a step
            writer.write(topic, cdr(msg), taken, taken, sequence[topic])
    writer.close()
    return {key: np.asarray(value) for key, value in log.items() if key != "heel_orientation"}
