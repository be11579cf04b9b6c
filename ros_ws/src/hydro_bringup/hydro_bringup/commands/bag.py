"""
Inspect and repair rosbag2 bags (directory, bare .mcap, split, older metadata versions).

  hydro bag info BAG       files, size, duration, start and end, messages per topic with
                           type and serialization format (what `ros2 bag info` shows)
  hydro bag recover BAG    rewrite files a crashed recorder left without summary, keep the
                           originals as *.damaged (never overwriting an earlier backup),
                           regenerate metadata.yaml; an intact bag is left untouched
"""
from __future__ import annotations

import argparse
import sys


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="bag_command", metavar="ACTION", required=True)
    info = sub.add_parser("info", help="what ros2 bag info shows")
    info.add_argument("bag", metavar="BAG", help="bag directory or .mcap file")
    rec = sub.add_parser("recover", help="make a bag whole after its recorder was killed")
    rec.add_argument("bag", metavar="BAG", help="bag directory or .mcap file")


def _size(n: int) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{n} B"
        n /= 1024
    return f"{n} B"


def info_text(bag) -> str:
    from hydro_bringup.bag.metadata import iso

    duration = (bag.end_ns - bag.start_ns) / 1e9 if bag.message_count else 0.0
    meta = (bag.metadata or {}).get("rosbag2_bagfile_information", {})
    lines = [f"Files:             {bag.files[0].name}"] + [f"                   {f.name}"
                                                           for f in bag.files[1:]]
    lines += [f"Bag size:          {_size(sum(r.size for r in bag.reports))}",
              "Storage id:        mcap",
              f"Metadata version:  {meta.get('version', 'none (no metadata.yaml)')}",
              f"ROS distro:        {meta.get('ros_distro', 'unknown')}",
              f"Duration:          {duration:.9f}s",
              f"Start:             {iso(bag.start_ns)} ({bag.start_ns / 1e9:.9f})",
              f"End:               {iso(bag.end_ns)} ({bag.end_ns / 1e9:.9f})",
              f"Messages:          {bag.message_count}",
              ]
    topics = sorted(bag.topics.values(), key=lambda t: t.name)
    for i, t in enumerate(topics):
        prefix = "Topic information: " if i == 0 else " " * 19
        lines.append(f"{prefix}Topic: {t.name} | Type: {t.type} | Count: {t.message_count} | "
                     f"Serialization Format: {t.serialization_format}")
    if not topics:
        lines.append("Topic information: (none)")
    custom = meta.get("custom_data")
    if custom:
        from hydro_bringup.bag.metadata import EMBEDDED_PREFIX

        shown = [f"{k}={v}" if not str(k).startswith(EMBEDDED_PREFIX)
                 else f"{k}=({len(str(v).splitlines())} lines of YAML)" for k, v in custom.items()]
        lines.append("Custom data:       " + ", ".join(shown))
    for r in bag.damaged:
        lines.append(f"Damaged:           {r.path.name}: {r.problem}; {r.message_count} messages "
                     f"readable - run `hydro bag recover {bag.path}`")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from hydro_bringup.bag.reader import open_bag, recover
    from hydro_bringup.bag.errors import BagError
    from hydro_bringup.errors import UserError

    try:
        if args.bag_command == "info":
            bag = open_bag(args.bag)
            print(info_text(bag))
            if bag.damaged:
                print(f"hydro bag: error: {len(bag.damaged)} file(s) of '{args.bag}' damaged (see "
                      f"above); run `hydro bag recover {args.bag}`", file=sys.stderr)
                return 1
            return 0
        repaired = recover(args.bag)
    except BagError as exc:
        raise UserError(str(exc)) from None
    if not repaired:
        print(f"{args.bag}: every file is intact; nothing to recover")
    for path, count, backup in repaired:
        print(f"recovered {count} messages into {path} (the damaged original is kept as "
              f"{backup.name})")
    return 0
