"""
Record topics to a rosbag2 bag: a directory with metadata.yaml (version 9) and NAME_0.mcap, ...

Subscribes raw (no decoding), picks up topics that appear mid-run, stores the publishers'
QoS and type hash, and closes the bag properly on Ctrl-C or SIGTERM. After a SIGKILL,
everything older than the last flush (--flush-period, default 0.25 s) is kept and
`hydro bag recover DIR` makes the bag whole. Bags open in `ros2 bag info/play` and Foxglove.
"""
from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    from hydro_bringup.bag.recorder import add_arguments as recorder_arguments

    recorder_arguments(p)


def run(args: argparse.Namespace) -> int:
    from hydro_bringup.bag.recorder import record

    return record(args)
