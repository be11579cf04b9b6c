"""
What rosbag2 stores about a topic: the full message definition, the QoS text, the type class.

`message_definition` follows rosbag2's LocalMessageDefinitionSource exactly: the root
``.msg`` text, then for each dependency (sorted, depth first, once) a newline, 80 ``=``,
``MSG: pkg/Type`` and its text. `qos_profiles_yaml` writes offered QoS the way rosbag2
serialises them for metadata version 9 (policy names as strings).
"""
from __future__ import annotations

import importlib
import os
import re
import sys
from functools import lru_cache
from pathlib import Path

FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
              "int32",
              "uint32", "int64", "uint64", "string"}
DELIMITER = "=" * 80 + "\n"


class DefinitionNotFound(LookupError):
    pass


def _share_dirs() -> list[Path]:
    dirs = [Path(p) / "share" for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)
            if p]
    return dirs + [Path(sys.prefix) / "share"]


def _split(type_name: str) -> tuple[str, str, str]:
    parts = type_name.split("/")
    if len(parts) == 2:
        return parts[0], "msg", parts[1]
    if len(parts) == 3:
        return parts[0], parts[1], parts[2]
    raise DefinitionNotFound(f"type name {type_name!r} is not pkg/Type or pkg/msg/Type")


@lru_cache(maxsize=None)
def _msg_text(type_name: str) -> str:
    package, namespace, name = _split(type_name)
    for share in _share_dirs():
        path = share / package / namespace / f"{name}.msg"
        if path.is_file():
            return path.read_text()
    raise DefinitionNotFound(f"no .msg definition of {type_name} under "
                             f"{', '.join(map(str, _share_dirs()))}")


def _dependencies(text: str, package: str) -> list[str]:
    deps = set()
    for match in FIELD_TYPE.finditer(text):
        t = match.group(1)
        if t in PRIMITIVES:
            continue
        deps.add(t if "/" in t else f"{package}/{t}")
    return sorted(deps)


@lru_cache(maxsize=None)
def message_definition(type_name: str) -> tuple[str, str]:
    """Return (encoding, full text) of a type as rosbag2 writes it into the MCAP schema record."""
    seen: set[str] = set()

    def append(t: str, depth: int) -> str:
        if depth <= 0:
            raise DefinitionNotFound(f"definition of {type_name} nests too deep")
        text = _msg_text(t)
        result = text
        for dep in _dependencies(text, _split(t)[0]):
            if dep not in seen:
                seen.add(dep)
                result += "\n" + DELIMITER + f"MSG: {dep}\n" + append(dep, depth - 1)
        return result

    return "ros2msg", append(type_name, 50)


def message_class(type_name: str):
    """Return the installed Python class of `pkg/msg/Type`, or None when no module provides it."""
    try:
        package, namespace, name = _split(type_name)
        return getattr(importlib.import_module(f"{package}.{namespace}"), name)
    except (ImportError, AttributeError, DefinitionNotFound):
        return None


HISTORY = {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"}
RELIABILITY = {0: "system_default", 1: "reliable", 2: "best_effort", 3: "unknown",
               4: "best_available"}
DURABILITY = {0: "system_default", 1: "transient_local", 2: "volatile", 3: "unknown",
              4: "best_available"}
LIVELINESS = {0: "system_default", 1: "automatic", 2: "deprecated", 3: "manual_by_topic",
              4: "unknown",
              5: "best_available"}
INFINITE_NS = 0x7FFFFFFFFFFFFFFF
MIN_REPLAY_DEPTH = 100


def _duration(d) -> tuple[int, int]:
    ns = d.nanoseconds if hasattr(d, "nanoseconds") else int(d)
    if ns >= INFINITE_NS:            # RMW_DURATION_INFINITE, as rosbag2 writes it
        return 9223372036, 854775807
    return ns // 1_000_000_000, ns % 1_000_000_000


def qos_profiles_yaml(profiles) -> str:
    """Turn rclpy QoSProfile objects into the YAML text of offered_qos_profiles (v9)."""
    if not profiles:
        return ""
    lines = []
    for p in profiles:
        dl, ls, lease = (_duration(p.deadline), _duration(p.lifespan),
                         _duration(p.liveliness_lease_duration))
        lines += [f"- history: {HISTORY.get(int(p.history), 'unknown')}",
                  f"  depth: {int(p.depth)}",
                  f"  reliability: {RELIABILITY.get(int(p.reliability), 'unknown')}",
                  f"  durability: {DURABILITY.get(int(p.durability), 'unknown')}",
                  "  deadline:", f"    sec: {dl[0]}", f"    nsec: {dl[1]}",
                  "  lifespan:", f"    sec: {ls[0]}", f"    nsec: {ls[1]}",
                  f"  liveliness: {LIVELINESS.get(int(p.liveliness), 'unknown')}",
                  "  liveliness_lease_duration:", f"    sec: {lease[0]}", f"    nsec: {lease[1]}",
                  "  avoid_ros_namespace_conventions: "
                  f"{'true' if p.avoid_ros_namespace_conventions else 'false'}"]
    return "\n".join(lines)


def qos_from_yaml(text: str):
    """
    Return the first profile of an offered_qos_profiles text as an rclpy QoSProfile.

    Any rosbag2 version's text is read.
    """
    import yaml
    from rclpy.duration import Duration
    from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                           ReliabilityPolicy)

    try:
        profiles = yaml.safe_load(text) if text else None
    except yaml.YAMLError:
        profiles = None
    if not profiles or not isinstance(profiles, list) or not isinstance(profiles[0], dict):
        return QoSProfile(depth=10)
    p = profiles[0]

    def policy(enum, names: dict, value, default):
        if isinstance(value, int):
            return enum(value) if value in names else default
        for k, v in names.items():
            if v == value:
                return enum(k)
        return default

    history = policy(HistoryPolicy, HISTORY, p.get("history"), HistoryPolicy.KEEP_LAST)
    # discovery does not carry the publisher's depth (recorded as 0): keep a deep queue on replay
    depth = max(int(p.get("depth") or 0), MIN_REPLAY_DEPTH)
    if history not in (HistoryPolicy.KEEP_LAST, HistoryPolicy.KEEP_ALL):
        history = HistoryPolicy.KEEP_LAST
    qos = QoSProfile(history=history, depth=depth,
                     reliability=policy(ReliabilityPolicy, RELIABILITY, p.get("reliability"),
                                        ReliabilityPolicy.RELIABLE),
                     durability=policy(DurabilityPolicy, DURABILITY, p.get("durability"),
                                       DurabilityPolicy.VOLATILE),
                     liveliness=policy(LivelinessPolicy, LIVELINESS, p.get("liveliness"),
                                       LivelinessPolicy.AUTOMATIC))
    lifespan = p.get("lifespan") or {}
    ns = int(lifespan.get("sec", 0)) * 1_000_000_000 + int(lifespan.get("nsec", 0))
    if 0 < ns < INFINITE_NS:
        qos.lifespan = Duration(nanoseconds=ns)
    return qos
