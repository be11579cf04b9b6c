"""
A rosbag2 bag's metadata.yaml (version 9): its topics, files and custom data.

What the writer writes, the reader reads back and recovery rewrites: one description of the
format for all three.
"""
from __future__ import annotations

import datetime as _dt
import os
from dataclasses import dataclass
from pathlib import Path

import yaml

VERSION = 9
ROS_DISTRO = "jazzy"
# the scenario and parameter files a run used (hydro_plant.scenario_files roles), as text:
# custom_data keys EMBEDDED_PREFIX + role, and an MCAP metadata record EMBEDDED_RECORD per file
EMBEDDED_PREFIX = "hydro_yaml:"
EMBEDDED_RECORD = "hydro_files"


@dataclass
class Topic:
    name: str
    type: str
    offered_qos_profiles: str = ""
    type_description_hash: str = ""
    serialization_format: str = "cdr"
    message_count: int = 0
    definition: tuple[str, str] | None = None      # (encoding, text); looked up when None


@dataclass
class FileStats:
    path: str
    start_ns: int | None = None
    end_ns: int | None = None
    message_count: int = 0


def _duration_entry(ns: int) -> dict:
    return {"nanoseconds": int(ns)}


def bag_metadata(topics: list[Topic], files: list[FileStats], compression_format: str = "",
                 custom_data: dict | None = None) -> dict:
    """Return the metadata.yaml document of rosbag2 version 9."""
    starts = [f.start_ns for f in files if f.start_ns is not None]
    ends = [f.end_ns for f in files if f.end_ns is not None]
    start = min(starts) if starts else 0
    return {"rosbag2_bagfile_information": {
        "version": VERSION, "storage_identifier": "mcap",
        "duration": _duration_entry(max(ends) - start if ends else 0),
        "starting_time": {"nanoseconds_since_epoch": int(start)},
        "message_count": sum(f.message_count for f in files),
        "topics_with_message_count": [
            {"topic_metadata": {"name": t.name, "type": t.type,
                                "serialization_format": t.serialization_format,
                                "offered_qos_profiles": t.offered_qos_profiles,
                                "type_description_hash": t.type_description_hash},
             "message_count": t.message_count} for t in topics],
        "compression_format": compression_format, "compression_mode": "",
        "relative_file_paths": [f.path for f in files],
        "files": [{"path": f.path,
                   "starting_time": {"nanoseconds_since_epoch": int(f.start_ns or 0)},
                   "duration": _duration_entry((f.end_ns or 0) - (f.start_ns or 0)),
                   "message_count": f.message_count} for f in files],
        "custom_data": dict(custom_data) if custom_data else None, "ros_distro": ROS_DISTRO}}


def write_metadata(directory: Path, document: dict) -> None:
    """Write metadata.yaml atomically (a crash never leaves half a file)."""
    tmp = directory / "metadata.yaml.tmp"
    with open(tmp, "w") as fh:
        yaml.safe_dump(document, fh, sort_keys=False)
    os.replace(tmp, directory / "metadata.yaml")


def recorded_counts(directory: Path) -> dict[str, int]:
    """
    Messages per topic that a bag's metadata.yaml reports so far ({} while it cannot be read).

    A recording rewrites it at every flush, so this follows a recording in progress.
    """
    try:
        info = yaml.safe_load((Path(directory)
                               / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        return {e["topic_metadata"]["name"]: int(e["message_count"])
                for e in info["topics_with_message_count"]}
    except (OSError, yaml.YAMLError, KeyError, TypeError):
        return {}


def iso(ns: int) -> str:
    return _dt.datetime.fromtimestamp(ns / 1e9,
                                      tz=_dt.timezone.utc).isoformat(timespec="milliseconds")
