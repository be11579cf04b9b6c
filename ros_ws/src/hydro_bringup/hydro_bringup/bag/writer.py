"""
Write a rosbag2 bag (metadata.yaml version 9 + MCAP files) as rosbag2's MCAP plugin does.

Per file: profile ``ros2``; one ``ros2msg`` schema per type with the full definition; one
``cdr`` channel per topic with ``offered_qos_profiles`` and ``topic_type_hash``; messages
with log time = receive time and publish time = the source timestamp; zstd chunks with
message indexes, statistics and the summary; and a ``rosbag2`` metadata record holding
the bag's metadata YAML. Files split into ``NAME_1.mcap``, ... by size or duration.

Crash safety: `flush` (called on a timer by the recorder) closes the open chunk and
hands it to the kernel, so a SIGKILL loses at most the messages since the last flush;
`hydro bag recover` makes the damaged file whole again.
"""
from __future__ import annotations

import os
from pathlib import Path

import yaml
from mcap.writer import CompressionType, Writer

from .definitions import message_definition
from .errors import BagError
from .metadata import (EMBEDDED_PREFIX, EMBEDDED_RECORD, FileStats, Topic, bag_metadata,
                       write_metadata)


def prepare_directory(directory: Path) -> None:
    """Create the bag directory; fail at once (not at the first message) if that cannot work."""
    if directory.exists() and (not directory.is_dir() or any(directory.iterdir())):
        raise BagError(f"output '{directory}' already exists and is not an empty directory")
    if not directory.absolute().parent.is_dir():
        raise BagError(f"cannot record into '{directory}': its parent directory "
                       f"'{directory.absolute().parent}' does not exist (a typo? create it first)")
    try:
        directory.mkdir(exist_ok=True)
        probe = directory / ".write_probe"
        with open(probe, "wb") as fh:
            fh.write(b"\0" * 4096)
            fh.flush()
            os.fsync(fh.fileno())
        probe.unlink()
    except OSError as exc:
        raise BagError(f"cannot record into '{directory}': {exc.strerror or exc}") from None


class BagWriter:
    """A rosbag2 bag being written: `add_topic` (also mid-run), `write`, `flush`, `close`."""

    def __init__(self, directory: str | Path, max_bag_size: int = 0, max_bag_duration: float = 0.0,
                 compression: str = "zstd", chunk_size: int = 256 * 1024,
                 custom_data: dict | None = None, embedded: dict[str, str] | None = None) -> None:
        """
        Create the bag directory and its first file.

        `embedded`: the scenario_files texts of the run, role -> YAML text, stored in
        custom_data (``hydro_yaml:<role>``) and as the MCAP metadata record ``hydro_files`` at
        the start of every file, so a bag, or one of its files, stands alone.
        """
        self.directory = Path(directory)
        prepare_directory(self.directory)
        self.name = self.directory.name
        self.max_bag_size, self.max_bag_duration_ns = int(max_bag_size), int(max_bag_duration
                                                                             * 1e9)
        self.compression = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                            "none": CompressionType.NONE}[compression]
        self.chunk_size = chunk_size
        self.embedded = dict(embedded or {})
        self.custom_data = {**dict(custom_data or {}),
                            **{EMBEDDED_PREFIX + k: v for k, v in self.embedded.items()}}
        self.topics: dict[str, Topic] = {}
        self.files: list[FileStats] = []
        self._writer: Writer | None = None
        self._stream = None
        self._schema_ids: dict[str, int] = {}
        self._channel_ids: dict[str, int] = {}
        self.closed = False
        self._open_next_file()
        self.write_metadata()

    # --- files
    def _open_next_file(self) -> None:
        path = self.directory / f"{self.name}_{len(self.files)}.mcap"
        try:
            self._stream = open(path, "wb")
        except OSError as exc:
            raise BagError(f"cannot create '{path}': {exc.strerror}") from None
        # enable_data_crcs: the DataEnd CRC covers what the chunk CRCs do not (the rosbag2 Metadata
        # record, message indexes), so a reader can tell any damaged byte from a whole file.
        self._writer = Writer(self._stream, chunk_size=self.chunk_size,
                              compression=self.compression,
                              enable_data_crcs=True)
        self._writer.start(profile="ros2",
                           library="hydro rosbag2-compatible recorder (mcap-python)")
        self._schema_ids, self._channel_ids = {}, {}
        self.files.append(FileStats(path=path.name))
        if self.embedded:
            self._writer.add_metadata(EMBEDDED_RECORD, self.embedded)
        for topic in self.topics.values():
            self._register(topic)

    def _finish_file(self) -> None:
        self._writer.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(
            self.metadata()["rosbag2_bagfile_information"], sort_keys=False)})
        self._writer.finish()
        self._stream.close()

    def _register(self, topic: Topic) -> None:
        if topic.type not in self._schema_ids:
            encoding, text = topic.definition or message_definition(topic.type)
            self._schema_ids[topic.type] = self._writer.register_schema(topic.type, encoding,
                                                                        text.encode())
        self._channel_ids[topic.name] = self._writer.register_channel(
            topic.name, topic.serialization_format, self._schema_ids[topic.type],
            {"offered_qos_profiles": topic.offered_qos_profiles,
             "topic_type_hash": topic.type_description_hash})

    def _should_split(self, log_time_ns: int) -> bool:
        current = self.files[-1]
        if current.message_count == 0:
            return False
        if self.max_bag_size and self._stream.tell() >= self.max_bag_size:
            return True
        return bool(self.max_bag_duration_ns and log_time_ns
                    - current.start_ns >= self.max_bag_duration_ns)

    # --- public
    def add_topic(self, topic: Topic) -> None:
        if topic.name in self.topics:
            return
        if topic.definition is None:
            topic.definition = message_definition(topic.type)
        self.topics[topic.name] = topic
        self._register(topic)

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int,
              sequence: int = 0) -> None:
        if self._should_split(log_time_ns):
            self._finish_file()
            self._open_next_file()
        self._writer.add_message(self._channel_ids[topic], log_time=log_time_ns, data=data,
                                 publish_time=publish_time_ns, sequence=sequence & 0xFFFFFFFF)
        f = self.files[-1]
        f.start_ns = log_time_ns if f.start_ns is None else min(f.start_ns, log_time_ns)
        f.end_ns = log_time_ns if f.end_ns is None else max(f.end_ns, log_time_ns)
        f.message_count += 1
        self.topics[topic].message_count += 1

    def flush(self) -> None:
        """
        Close the open chunk and hand everything to the kernel.

        What is flushed survives a SIGKILL of this process.
        """
        self._writer.flush()

    def close(self) -> None:
        if self.closed:
            return
        self._finish_file()
        self.write_metadata()
        self.closed = True

    # --- metadata
    def metadata(self) -> dict:
        return bag_metadata(list(self.topics.values()), self.files, custom_data=self.custom_data)

    def write_metadata(self) -> None:
        write_metadata(self.directory, self.metadata())
