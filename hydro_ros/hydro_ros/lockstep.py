"""
The lockstep bookkeeping of the nodes, without ROS: testable with a fake clock and plant.

`StampSync` collects a step's inputs from several topics (each message given with its
control step k, i.e. the sim time t_k = k T of its stamp), `BurstLog` logs rejected
inputs once per burst, and `LockstepStepping` decides when a plant node steps (held for
~/start, on the command of the current step, or without it after a wall-time wait);
`LoopLatency` times each step from its measurement going out to its command coming in.
The nodes only convert messages and stamps; `ros_interface` re-exports these.
"""
from __future__ import annotations

import collections
import time
from typing import Callable, Generic, Protocol, TypeVar

Command = TypeVar("Command")


class StampSync:
    """
    Collects messages of several topics by step; calls back once all topics of a step arrived.

    Steps complete in any order; pending steps older than a completed step are dropped
    (`dropped` counts them), and at most `max_pending` steps are kept, so memory stays
    bounded. A message of the first topic for the step completed last is a resend (the
    plant republishes while it waits, e.g. before every subscriber matched):
    `on_repeat(step)` lets the node republish its own output for that step, so the loop
    recovers from a message lost during discovery. Only this class edits its fields.
    """

    def __init__(self, topics: list[str], callback: Callable[[int, dict], None],
                 on_repeat: Callable[[int], None] | None = None, max_pending: int = 1000) -> None:
        self.topics = tuple(topics)
        self.callback, self.on_repeat, self.max_pending = callback, on_repeat, max_pending
        self._pending: dict[int, dict] = {}
        self._last_completed = -1
        self.dropped = 0

    @property
    def last_completed(self) -> int:
        """Return the newest step that completed (-1 before the first)."""
        return self._last_completed

    @property
    def pending_steps(self) -> int:
        return len(self._pending)

    def store(self, topic: str, step: int, msg) -> bool:
        """
        Keep `msg` as step's input on `topic`; return whether the step is kept.

        False (and nothing kept) for a step already completed, calling `on_repeat` for a resend of
        the last one, and for a step older than the `max_pending` kept (dropped at once, counted:
        e.g. a lagging topic's message for a step whose other inputs were already dropped).
        """
        if step <= self._last_completed:
            resend = step == self._last_completed and topic == self.topics[0]
            if resend and self.on_repeat is not None:
                self.on_repeat(step)
            return False
        self._pending.setdefault(step, {})[topic] = msg
        while len(self._pending) > self.max_pending:
            del self._pending[min(self._pending)]
            self.dropped += 1
        return step in self._pending

    def add(self, topic: str, step: int, msg) -> None:
        """Store `msg`; once every topic of `step` is in, complete it and call back."""
        if self.store(topic, step, msg) and len(self._pending[step]) == len(self.topics):
            self.callback(step, self._complete(step))

    def waiting_for(self, topic: str) -> list[int]:
        """Return the pending steps that have every input but `topic`, oldest first."""
        return sorted(s for s, slot in self._pending.items()
                      if topic not in slot and len(slot) == len(self.topics) - 1)

    def complete_without(self, step: int, topic: str) -> bool:
        """
        Complete `step` without its `topic` if every other input of it is in; True if it did.

        No callback: the caller answers it.
        """
        slot = self._pending.get(step)
        if slot is None or not all(t in slot for t in self.topics if t != topic):
            return False
        self._complete(step)
        return True

    def _complete(self, step: int) -> dict:
        slot = self._pending.pop(step)
        for old in [s for s in self._pending if s < step]:
            del self._pending[old]
            self.dropped += 1
        self._last_completed = step
        return slot


class Logger(Protocol):
    def warning(self, message: str) -> None: ...


class BurstLog:
    """
    Counts rejected inputs and logs once per burst.

    At the first rejection of a burst, and when the burst ends (the next accepted input), with how
    many it held.
    """

    def __init__(self, logger: Logger, what: str) -> None:
        self.logger, self.what = logger, what
        self.total = 0
        self.in_burst = 0

    def reject(self, reason: str) -> None:
        self.total += 1
        self.in_burst += 1
        if self.in_burst == 1:
            self.logger.warning(f"{self.what}: {reason} (logged once per burst)")

    def accept(self) -> None:
        if self.in_burst:
            self.logger.warning(f"burst of {self.in_burst} {self.what} ended "
                                f"({self.total} in all)")
            self.in_burst = 0


class Stepped(Protocol):
    @property
    def steps(self) -> int:
        """Control periods taken so far: the step whose command the plant waits for."""


STARTUP_S = 1.0     # s of sim time: the start-up, after which no command may time out


class LockstepStepping(Generic[Command]):
    """
    When a plant node steps, for the one-axis and the arm plant.

    `Command`: the valve voltage [V], or one per joint.

    Lockstep: the plant steps when the valid command of its current step arrives. A step
    without a valid command of its own (none within `command_wait` s of wall time after the
    step's measurement went out, armed from the first valid command on, or the one that
    came was rejected) runs on the newest valid command while that is younger than
    `command_timeout` s of sim time, else with `null_command`; each such null step is a
    command timeout (counted, logged once per burst). Realtime (`tick` on a wall timer):
    the newest command while it is younger than `command_timeout` s, both since it came (wall
    time) and since the step it was computed for (sim time), else null. With `holding`
    nothing steps until `start()`. Stepping stops at `final_step`. `command_wait` and
    `command_timeout` may be changed while running.
    """

    def __init__(self, plant: Stepped, advance: Callable[[Command], None], *, final_step: int,
                 period: float, null_command: Command, command_wait: float, command_timeout: float,
                 holding: bool, timeout_log: BurstLog, mode: str = "lockstep",
                 clock: Callable[[], float] = time.monotonic) -> None:
        """
        `advance(command)`: step the plant one control period `period` [s] and publish.

        `clock`: wall time [s].
        """
        self.plant, self.advance, self.clock = plant, advance, clock
        self.final_step, self.period, self.mode = final_step, period, mode
        self.null_command = null_command
        self.command_wait, self.command_timeout = command_wait, command_timeout
        self.holding, self.timeout_log = holding, timeout_log
        self.command: Command = null_command
        self.command_step = -1                   # step the newest valid command was computed for
        self.command_wall: float | None = None   # wall time it arrived
        self.published_wall = clock()            # when the current step's measurement went out
        self.missing = self.timeouts = self.late = 0
        # foreign publisher(s) on the command topic: every step with the valve at null
        self.guarded = False
        self.guarded_steps = 0
        # command timeouts after the start-up second (sim time): what a run must not have
        self.timeouts_after_startup = 0
        self.startup_steps = int(round(STARTUP_S / period))

    @property
    def finished(self) -> bool:
        return self.plant.steps >= self.final_step

    def may_step(self) -> bool:
        return not self.finished and not self.holding

    def start(self) -> str:
        """~/start: release a held plant (and step if the held step's command is already in)."""
        if not self.holding:
            return "already running"          # a request sent again: its answer was lost
        self.holding = False
        self.published_wall = self.clock()
        in_already = self.command_step == self.plant.steps
        if self.mode == "lockstep" and in_already and not self.finished:
            self._advance(self.command)
        return "started"

    def accept(self, step: int, command: Command) -> None:
        """Take a valid command for `step`; lockstep steps on it if it is the current one's."""
        if step < self.command_step:
            return                                  # older than one we already have
        self.command, self.command_step, self.command_wall = command, step, self.clock()
        if self.mode == "lockstep" and step == self.plant.steps and self.may_step():
            self.timeout_log.accept()
            self._advance(command)

    def reject(self, step: int) -> None:
        """
        Note that the command of `step` was rejected.

        If it was the current step's, it will not come: fail safe now rather than wait.
        """
        if self.mode == "lockstep" and step == self.plant.steps and self.may_step():
            self.step_without_command()

    def guard(self, engaged: bool) -> None:
        """
        Engage (a foreign publisher on the command topic) or release the command guard.

        While engaged, every step runs with `null_command`; on engaging, the newest command is
        forgotten (it may be the foreign publisher's), so after the release only a command
        that came since counts.
        """
        if engaged and not self.guarded:
            self.command = self.null_command
        self.guarded = engaged

    def refuse(self, step: int) -> None:
        """Take a command that came while guarded: lockstep steps on it, with the valve at null."""
        if self.mode == "lockstep" and step == self.plant.steps and self.may_step():
            self._advance_guarded()

    def _advance_guarded(self) -> None:
        self.guarded_steps += 1
        self._advance(self.null_command)

    def watch(self) -> None:
        """
        Lockstep timer.

        The current step's command is `command_wait` s overdue: step without it (armed from the
        first valid command on: before it, nothing is connected yet).
        """
        overdue = self.clock() - self.published_wall > self.command_wait
        if self.command_step >= 0 and self.may_step() and overdue:
            self.step_without_command()

    def step_without_command(self) -> None:
        """
        Step with no valid command of its own.

        The newest valid one while it is younger than `command_timeout` (sim time), else
        `null_command`.
        """
        self.missing += 1
        age = (self.plant.steps - self.command_step) * self.period
        if self.command_step >= 0 and age <= self.command_timeout:
            self._advance(self.command)
            return
        self._count_timeout()
        self.timeout_log.reject(f"no valid command for {age * 1e3:.0f} ms of sim time at step "
                                f"{self.plant.steps}")
        self._advance(self.null_command)

    def tick(self) -> None:
        """
        Realtime timer, every control period.

        Step with the newest command (from the first one on, so the loop is connected), null when
        it is older than `command_timeout` s: since it arrived (wall time), or since the step it
        was computed for (sim time). The second catches a command that arrives new but was
        computed from an old measurement, e.g. the controller answering a link's backlog.
        """
        if self.finished or self.command_wall is None or self.holding:
            return
        if self.guarded:
            self._advance_guarded()
            return
        command = self.command
        arrived = self.clock() - self.command_wall
        computed = (self.plant.steps - self.command_step) * self.period
        age = max(arrived, computed)
        if age > self.command_timeout:
            self._count_timeout()
            self.timeout_log.reject(f"newest command {age:.3f} s old" + (
                f" (computed for step {self.command_step})" if computed > arrived else ""))
            command = self.null_command
        else:
            self.timeout_log.accept()
            if self.command_step < self.plant.steps:
                self.late += 1                      # not computed from the latest measurement
        self._advance(command)

    def _count_timeout(self) -> None:
        self.timeouts += 1
        self.timeouts_after_startup += int(self.plant.steps >= self.startup_steps)

    def _advance(self, command: Command) -> None:
        self.advance(command)
        self.published_wall = self.clock()


class LoopLatency:
    """
    The loop latency of a plant node: wall time from a step's measurement out to its command in.

    The newest `samples` latencies are kept; a measurement whose command never came is
    forgotten once `pending` newer ones are waiting.
    """

    def __init__(self, samples: int = 20000, pending: int = 5000,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.clock, self.pending = clock, pending
        self.sent: dict[int, float] = {}
        self.samples: collections.deque = collections.deque(maxlen=samples)

    def measurement_out(self, step: int) -> None:
        """Note that the measurement of `step` went out now."""
        self.sent[step] = self.clock()
        if len(self.sent) > self.pending:       # a command that never came: forget the oldest
            del self.sent[next(iter(self.sent))]      # (steps are inserted in order)

    def command_in(self, step: int) -> None:
        """Note that the command of `step` came in now."""
        sent = self.sent.pop(step, None)
        if sent is not None:
            self.samples.append(self.clock() - sent)

    def diagnostic_values(self) -> dict:
        """Return p50 and p99 [ms] ("nan" before any) and the number of samples."""
        lat = sorted(self.samples)
        p50 = f"{1e3 * lat[len(lat) // 2]:.3f}" if lat else "nan"
        p99 = f"{1e3 * lat[min(len(lat) - 1, int(0.99 * len(lat)))]:.3f}" if lat else "nan"
        return {"command_latency_p50_ms": p50, "command_latency_p99_ms": p99,
                "latency_samples": len(lat)}
