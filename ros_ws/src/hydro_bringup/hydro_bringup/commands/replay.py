"""
Replay a bag: republish its messages with their recorded timing and QoS.

Plays the suite's own bags and rosbag2's (split bags, older metadata versions, a bare
.mcap without metadata.yaml). Topics whose type has no installed Python module are
skipped with one warning each.
"""
from __future__ import annotations

import argparse
import signal
import time

from hydro_bringup import arguments

FOXGLOVE_LINGER = 1.0     # s the Foxglove server stays up after the last message


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("bag", metavar="BAG", help="bag directory or .mcap file")
    p.add_argument("--rate", type=float, default=1.0, help="playback speed factor (default 1)")
    p.add_argument("--loop", action="store_true", help="play again and again until stopped")
    p.add_argument("--topics", nargs="*", default=[], metavar="T", help="only these topics")
    p.add_argument("--exclude", nargs="*", default=[], metavar="T", help="not these topics")
    p.add_argument("--start-offset", type=arguments.finite, default=0.0, metavar="S",
                   help="skip the first S [s] of the bag (0 <= S <= the bag's duration; "
                   "default 0)")
    p.add_argument("--clock", nargs="?", const=40.0, type=float, metavar="HZ",
                   help="publish /clock with the bag time (default 40 Hz)")
    p.add_argument("--remap", nargs="*", default=[], metavar="FROM:=TO", help="publish FROM on TO")
    p.add_argument("--wait-for-subscribers", type=arguments.finite, default=None, metavar="S",
                   help="before playing, wait up to S seconds for every topic to have a "
                        "subscriber (default: up to 3 s for the subscribers that already exist "
                        "to be matched; 0: do not wait; with --foxglove: up to S s for a Foxglove "
                        "client to subscribe)")
    arguments.add_foxglove_arguments(p, "the bag's topics, as they are replayed,")


def run(args: argparse.Namespace) -> int:
    import rclpy

    from hydro_bringup.bag.reader import open_bag, require_intact
    from hydro_bringup.bag.errors import BagError
    from hydro_bringup.errors import UserError
    from hydro_bringup.bag.player import check_selection, parse_remaps, play

    if args.clock is not None and not args.clock > 0:
        raise UserError("--clock HZ must be > 0")
    try:
        bag = require_intact(open_bag(args.bag))
        remap = parse_remaps(args.remap)
        check_selection(bag, args.topics, args.exclude, args.start_offset)
        endpoint = arguments.foxglove_endpoint(args)
    except (BagError, ValueError) as exc:
        raise UserError(str(exc)) from None
    server = None
    if endpoint is not None:
        from hydro_bringup.live.live_view import BagServer

        names = {t.name for t in bag.topics.values()
                 if (not args.topics or t.name in args.topics) and t.name not in args.exclude}
        try:
            server = BagServer(bag, *endpoint, names)
        except ValueError as exc:
            raise UserError(str(exc)) from None
        print(f"serving {len(server.channels)} topics to Foxglove on {server.url}", flush=True)
        for topic, reason in server.skipped.items():
            print(f"  not served to Foxglove: {topic}: {reason}")
    stop = {"requested": False}
    signal.signal(signal.SIGINT, lambda *a: stop.__setitem__("requested", True))
    signal.signal(signal.SIGTERM, lambda *a: stop.__setitem__("requested", True))
    rclpy.init(args=["hydro_replay"], signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = rclpy.create_node("hydro_replay")
    try:
        report = play(node, bag, rate=args.rate, loop=args.loop, topics=args.topics,
                      exclude=args.exclude,
                      start_offset=args.start_offset, clock_hz=args.clock, remap=remap,
                      wait_for_subscribers=args.wait_for_subscribers,
                      spin=lambda t: rclpy.spin_once(node, timeout_sec=t),
                      should_stop=lambda: stop["requested"], foxglove=server)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    finally:
        if server is not None:
            # the SDK sends from its own queues and says nothing of when they are empty: give
            # the clients a moment to take the last messages before the server closes
            time.sleep(FOXGLOVE_LINGER)
            server.stop()
        node.destroy_node()
        rclpy.try_shutdown()
    total = sum(report.published.values())
    print(f"replayed {total} messages on {len(report.published)} topics in "
          f"{report.wall_time_s:.2f} s (rate "
          f"{args.rate:g}{', ' + str(report.loops) + ' loops' if args.loop else ''})")
    for topic, reason in report.skipped.items():
        print(f"  skipped {topic}: {reason}")
    return 0
