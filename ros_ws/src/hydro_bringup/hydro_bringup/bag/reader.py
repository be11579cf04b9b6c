"""
Read rosbag2 bags.

A directory with metadata.yaml (versions 4-9), a directory of .mcap files without it, or a bare
.mcap file; split bags in log-time order; damaged files too.

A file without a valid summary (a recorder killed mid-run) is scanned record by record
up to the first broken one; `Bag.damaged` says which files those are and how many
messages they still hold, and `recover` rewrites them whole.
"""
from __future__ import annotations

import heapq
import os
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import yaml
from mcap.reader import make_reader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from hydro_common.safe_yaml import YamlLimitError, load_yaml

from .errors import BagError
from .metadata import (EMBEDDED_PREFIX, EMBEDDED_RECORD, FileStats, Topic, bag_metadata,
                       write_metadata)

MCAP_MAGIC = b"\x89MCAP0\r\n"


@dataclass
class RawMessage:
    topic: str
    type: str
    data: bytes
    log_time: int          # ns, receive time
    publish_time: int      # ns
    sequence: int


@dataclass
class FileReport:
    path: Path
    size: int
    message_count: int = 0
    start_ns: int | None = None
    end_ns: int | None = None
    intact: bool = True
    problem: str = ""


@dataclass
class Bag:
    path: Path
    files: list[Path]
    metadata: dict | None
    topics: dict[str, Topic] = field(default_factory=dict)
    # type -> (encoding, text)
    schemas: dict[str, tuple[str, str]] = field(default_factory=dict)
    reports: list[FileReport] = field(default_factory=list)
    # the files' `hydro_files` metadata record (role -> YAML text), {} without one
    records: dict[str, str] = field(default_factory=dict)

    @property
    def custom_data(self) -> dict:
        """Return the custom data of metadata.yaml ({} without either)."""
        info = (self.metadata or {}).get("rosbag2_bagfile_information") or {}
        return dict(info.get("custom_data") or {})

    @property
    def embedded(self) -> dict[str, str]:
        """
        Return the scenario and parameter files the run used, role -> text ({} in older bags).

        From metadata.yaml's custom_data when the bag has one (it is the bag's record of the
        run), else from the MCAP files' own record (a bare file, a directory of files).
        """
        if self.metadata is None:
            return dict(self.records)
        return {k[len(EMBEDDED_PREFIX):]: v for k, v in self.custom_data.items()
                if isinstance(k, str) and k.startswith(EMBEDDED_PREFIX) and isinstance(v, str)}

    @property
    def damaged(self) -> list[FileReport]:
        return [r for r in self.reports if not r.intact]

    @property
    def message_count(self) -> int:
        return sum(r.message_count for r in self.reports)

    @property
    def start_ns(self) -> int:
        starts = [r.start_ns for r in self.reports if r.start_ns is not None]
        return min(starts) if starts else 0

    @property
    def end_ns(self) -> int:
        ends = [r.end_ns for r in self.reports if r.end_ns is not None]
        return max(ends) if ends else 0

    def messages(self, topics: set[str] | None = None,
                 exclude: set[str] | None = None) -> Iterator[RawMessage]:
        """Every message of every file in log-time order (files of a split bag are merged)."""
        streams = [_file_messages(p, topics, exclude) for p in self.files]
        return heapq.merge(*streams, key=lambda m: m.log_time)


def _scan(path: Path) -> Iterator[tuple]:
    """Record of an MCAP file in file order, stopping quietly at a truncated or broken end."""
    with open(path, "rb") as fh:
        reader = StreamReader(fh, skip_magic=False, emit_chunks=False, validate_crcs=True)
        try:
            for record in reader.records:
                yield record
        # untrusted bytes: a decompressor, CRC or struct error, ...
        except Exception as exc:  # noqa: BLE001
            yield ("broken", f"{type(exc).__name__}: {exc}")


def _file_messages(path: Path, topics: set[str] | None,
                   exclude: set[str] | None) -> Iterator[RawMessage]:
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    pending: list[RawMessage] = []
    for record in _scan(path):
        if isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            channels[record.id] = record
        elif isinstance(record, Message):
            ch = channels.get(record.channel_id)
            if (ch is None or (topics and ch.topic not in topics)
                    or (exclude and ch.topic in exclude)):
                continue
            schema = schemas.get(ch.schema_id)
            pending.append(RawMessage(ch.topic, schema.name if schema else "", record.data,
                                      record.log_time,
                                      record.publish_time, record.sequence))
    pending.sort(key=lambda m: m.log_time)       # chunks are in order; within, sort to be sure
    yield from pending


def _bag_files(path: Path) -> tuple[list[Path], dict | None]:
    if path.is_file():
        if path.suffix != ".mcap":
            raise BagError(f"'{path}' is not a bag: expected a bag directory or an .mcap file")
        return [path], None
    if not path.is_dir():
        raise BagError(f"'{path}' does not exist")
    meta_path = path / "metadata.yaml"
    metadata = None
    if meta_path.is_file():
        try:
            metadata = load_yaml(meta_path, "bag metadata")
            info = metadata["rosbag2_bagfile_information"]
            names = info.get("relative_file_paths") or [f["path"] for f in info.get("files", [])]
        except YamlLimitError as exc:
            raise BagError(str(exc)) from None
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            raise BagError(f"'{meta_path}' is not rosbag2 metadata: not valid YAML"
                           + (f" (line {mark.line + 1})" if mark else "")) from None
        except (KeyError, TypeError, AttributeError):
            raise BagError(f"'{meta_path}' is not rosbag2 metadata: no "
                           f"rosbag2_bagfile_information with the bag's files") from None
        _refuse_outside(path, names)
        files = [path / n for n in names]
        missing = [str(f) for f in files if not f.is_file()]
        if missing:
            raise BagError(f"metadata.yaml of '{path}' lists files that are missing: "
                           f"{', '.join(missing)}")
        if info.get("storage_identifier") not in (None, "mcap"):
            raise BagError(f"'{path}' uses storage '{info.get('storage_identifier')}'; only mcap "
                           "is supported")
        return files, metadata
    files = sorted(path.glob("*.mcap"), key=lambda p: (len(p.name), p.name))
    if not files:
        raise BagError(f"'{path}' holds no metadata.yaml and no .mcap file: not a bag")
    return files, None


def _refuse_outside(path: Path, names: list) -> None:
    """
    Refuse (BagError) a file entry of metadata.yaml that is not a relative path inside the bag.

    Such as `../victim/victim_0.mcap` or an absolute path: no bag command reads or rewrites a
    file outside the bag directory.
    """
    for name in names:
        parts = Path(os.path.normpath(name)).parts if isinstance(name, str) and name else ("..",)
        if Path(str(name)).is_absolute() or not parts or parts[0] == "..":
            raise BagError(f"metadata.yaml of '{path}' lists the file {name!r}, which is not "
                           f"inside the bag directory; refusing to read or write it")


def open_bag(path: str | Path) -> Bag:
    """Open and survey a bag; raises BagError (never a traceback) for anything that is not one."""
    path = Path(path)
    files, metadata = _bag_files(path)
    bag = Bag(path=path, files=files, metadata=metadata)
    qos_by_topic = {}
    if metadata:
        for entry in (metadata["rosbag2_bagfile_information"].get("topics_with_message_count", [])
                      or []):
            tm = entry.get("topic_metadata", {})
            qos_by_topic[tm.get("name")] = (tm.get("offered_qos_profiles") or "",
                                            tm.get("type_description_hash", ""))
    for f in files:
        report = FileReport(path=f, size=f.stat().st_size)
        with open(f, "rb") as fh:
            head = fh.read(8)
        if head != MCAP_MAGIC:
            raise BagError(f"'{f}' is not an MCAP file (bad magic)")
        report.problem = _summary_problem(f)
        report.intact = not report.problem
        channels: dict[int, Channel] = {}
        schemas: dict[int, Schema] = {}
        for record in _scan(f):
            if isinstance(record, tuple):
                report.intact, report.problem = (
                    False, f"truncated or corrupt after record data: {record[1]}")
                break
            if isinstance(record, Metadata) and record.name == EMBEDDED_RECORD:
                for key, value in record.metadata.items():
                    bag.records.setdefault(key, value)
            elif isinstance(record, Schema):
                schemas[record.id] = record
                bag.schemas.setdefault(record.name,
                                       (record.encoding, record.data.decode(errors="replace")))
            elif isinstance(record, Channel):
                channels[record.id] = record
                schema = schemas.get(record.schema_id)
                type_name = schema.name if schema else ""
                qos, hsh = qos_by_topic.get(record.topic,
                                            (record.metadata.get("offered_qos_profiles", ""),
                                             record.metadata.get("topic_type_hash", "")))
                bag.topics.setdefault(record.topic, Topic(
                    name=record.topic, type=type_name, offered_qos_profiles=qos,
                    type_description_hash=hsh, serialization_format=record.message_encoding))
            elif isinstance(record, Message):
                ch = channels.get(record.channel_id)
                if ch is not None:
                    bag.topics[ch.topic].message_count += 1
                report.message_count += 1
                t = record.log_time
                report.start_ns = t if report.start_ns is None else min(report.start_ns, t)
                report.end_ns = t if report.end_ns is None else max(report.end_ns, t)
        bag.reports.append(report)
    return bag


def require_intact(bag: Bag) -> Bag:
    """
    Return the bag, if every file is whole.

    BagError naming the damaged ones otherwise (replaying or evaluating part of a run without
    saying so would mislead).
    """
    if bag.damaged:
        names = "; ".join(f"{r.path.name}: {r.problem} ({r.message_count} messages readable)"
                          for r in bag.damaged)
        raise BagError(f"'{bag.path}' is damaged ({names}); run `hydro bag recover {bag.path}` "
                       "first")
    return bag


# opcode, record length, summary_start, summary_offset_start, summary_crc
_FOOTER = struct.Struct("<BQQQI")


def _summary_problem(path: Path) -> str:
    """
    Why the file's summary cannot be trusted, or "" if it can.

    A footer, a summary that parses, and (when the writer recorded one) a matching summary CRC.
    """
    try:
        with open(path, "rb") as fh:
            if make_reader(fh).get_summary() is None:
                return "no summary or footer (the writer did not close the file)"
            size = fh.seek(0, os.SEEK_END)
            footer_at = size - len(MCAP_MAGIC) - _FOOTER.size
            fh.seek(footer_at)
            _, _, summary_start, _, summary_crc = _FOOTER.unpack(fh.read(_FOOTER.size))
            if summary_crc == 0:                 # CRC not written (allowed by the MCAP spec)
                return ""
            # the CRC covers the summary and the footer up to itself
            start = summary_start or footer_at
            fh.seek(start)
            covered = fh.read(footer_at + _FOOTER.size - 4 - start)
            return ("" if zlib.crc32(covered) == summary_crc
                    else "the summary section fails its CRC")
    except Exception:  # noqa: BLE001 - any failure to parse the summary means it is not valid
        return "no summary or footer (the writer did not close the file)"


def _backup_name(src: Path) -> Path:
    """
    Where the damaged original of `src` goes.

    ``<file>.damaged``, or, when an earlier recovery left that, ``<file>.2.damaged``,
    ``<file>.3.damaged``, ... (never overwritten).
    """
    candidate, n = src.with_name(src.name + ".damaged"), 1
    while candidate.exists() or candidate.is_symlink():
        n += 1
        candidate = src.with_name(f"{src.name}.{n}.damaged")
    return candidate


def recover(path: str | Path) -> list[tuple[Path, int, Path]]:
    """
    Rewrite every damaged file of a bag as a whole MCAP file holding all readable messages.

    Keep the original beside it (`_backup_name`), and regenerate metadata.yaml. Returns (file,
    messages recovered, backup) for each rewritten file; a bag without a damaged file is left
    untouched (not a byte, not a timestamp) and gives [].
    """
    from mcap.writer import CompressionType, Writer

    path = Path(path)
    bag = open_bag(path)
    if not bag.damaged:
        return []
    repaired = []
    for report in bag.damaged:
        src = report.path
        damaged = _backup_name(src)
        os.rename(src, damaged)
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        count = 0
        with open(src, "wb") as out:
            w = Writer(out, compression=CompressionType.ZSTD)
            w.start(profile="ros2", library="hydro bag recover (mcap-python)")
            schema_map, channel_map = {}, {}
            for record in _scan(damaged):
                if isinstance(record, tuple):
                    break
                if isinstance(record, Schema) and record.id not in schemas:
                    schemas[record.id] = record
                    schema_map[record.id] = w.register_schema(record.name, record.encoding,
                                                              record.data)
                elif isinstance(record, Channel) and record.id not in channels:
                    channels[record.id] = record
                    channel_map[record.id] = w.register_channel(record.topic,
                                                                record.message_encoding,
                                                                schema_map.get(record.schema_id,
                                                                               0), record.metadata)
                elif isinstance(record, Metadata) and record.name == EMBEDDED_RECORD:
                    w.add_metadata(record.name, record.metadata)
                elif isinstance(record, Message) and record.channel_id in channel_map:
                    w.add_message(channel_map[record.channel_id], record.log_time, record.data,
                                  record.publish_time,
                                  record.sequence)
                    count += 1
            w.finish()
        repaired.append((src, count, damaged))
    if path.is_dir():
        bag = open_bag(path)
        files = [FileStats(path=r.path.name, start_ns=r.start_ns, end_ns=r.end_ns,
                           message_count=r.message_count)
                 for r in bag.reports]
        custom = (bag.metadata or {}).get("rosbag2_bagfile_information", {}).get("custom_data")
        write_metadata(path, bag_metadata(list(bag.topics.values()), files, custom_data=custom))
    return repaired
