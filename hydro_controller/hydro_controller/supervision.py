"""
The controller's supervision of the observers, without ROS: swaps, failover, safe state.

The controller node asks the ROS graph which observers offer the estimate topic and
executes the decisions through the observers' lifecycle services; everything else is
here, driven by the wall time `now` [s] (monotonic) and the observers on the graph, so it
is tested with a fake clock.

Swaps: `plan` (the parameters active_observer and swap_at) and the swap schedule
("t:node;t:node") switch at a step boundary. Failover: the active observer's estimate
is missing for `timeout_periods` control periods. Lockstep: for max(K T, 0.5 s) of wall
time once everything else of a step is in, the observer silent for as long (one still
publishing estimates of older steps is catching up: a shadow that lagged, just swapped in,
answers its backlog first). Realtime: the newest measurement is more than
K steps ahead of the newest estimate (sim time) and the observer has been silent for
max(K T, 0.5 s) of wall time, so a merely late observer on a loaded machine is not
failed. Failover is armed only once the active observer delivered, or `ACTIVATION_GRACE`
after a switch (or after the observer confirmed its activation, if that came later). A
lockstep swap waits for its target to catch up: until the new observer has answered the
switch step, it may be silent for `CATCH_UP_WALL` (not `failover_wall`) while the loop
holds; one that does not catch up is failed over with how far behind it was. With no
standby the controller holds the valve at null (safe state) until an observer delivers or
appears.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

# s: failover never fires faster than this (wall time; a Python node on a loaded 2-core machine
# can stall for a quarter second)
MIN_FAILOVER_WALL = 0.5
ACTIVATION_GRACE = 2.0        # s: a just-activated observer gets this long before another failover
# s of silence a lockstep swap's target may keep before it has answered the switch step: a shadow
# that lagged republishes its last estimate on activation (an old step), then works through its
# backlog; a 2-core machine under load can stall it for longer than failover_wall (seen
# 2026-12-20: failed over 0.6 s after its activation, 2 of 40 runs)
CATCH_UP_WALL = 2.0


def parse_schedule(text: str) -> list[tuple[float, str]]:
    """'t:node;t:node' -> [(t [s], node), ...] sorted by time; ValueError names a bad item."""
    out = []
    for item in filter(None, (part.strip() for part in text.split(";"))):
        try:
            t, name = item.split(":", 1)
            out.append((float(t), name.strip()))
        except ValueError:
            raise ValueError(f"swap_schedule item {item!r} is not 'time:node'") from None
        if not out[-1][1] or not (math.isfinite(out[-1][0]) and out[-1][0] >= 0):
            raise ValueError(f"swap_schedule item {item!r} needs a time >= 0 and a node name")
    return sorted(out)


@dataclass(frozen=True)
class Switch:
    """At `step`, activate observer `activate` and deactivate `deactivate` (None: none)."""

    activate: str
    deactivate: str | None
    step: int
    event: str            # "step k (t = ... s): old -> new (reason)", as in the event lists
    failover: bool


@dataclass(frozen=True)
class SafeState:
    """No observer to fail over to: answer `step` with the valve at null; `entered`: it began."""

    step: int
    entered: bool


class ObserverSupervisor:
    """
    Which observer's estimates the controller uses, and when that changes.

    `failovers` and `swaps` list the events (see `Switch.event`); `safe_state` is true
    while no observer delivers and none is available to fail over to.
    """

    def __init__(self, active: str, control_period: float, mode: str, timeout_periods: int,
                 now: float, estimate_topic: str, schedule: str = "") -> None:
        """
        `active`: the observer node selected at start.

        `control_period` T [s]; `schedule`: planned swaps 't:node;t:node' [s]; `estimate_topic` for
        messages.
        """
        if mode not in ("lockstep", "realtime"):
            raise ValueError(f"mode must be lockstep or realtime, got {mode!r}")
        self.active, self.period, self.mode = active, control_period, mode
        self.topic, self.timeout_periods = estimate_topic, timeout_periods
        self._schedule = sorted((int(round(t / control_period)), name)
                                for t, name in parse_schedule(schedule))
        self.failovers: list[str] = []
        self.swaps: list[str] = []
        self.safe_state = False
        self._switches = 0
        self._switch_wall = now
        self._active_seen = False             # the active observer delivered since the switch
        self._waiting_since: float | None = None
        self._last_estimate_wall: float | None = None
        self._latest_estimate_step = -1
        self._switch_step = 0
        self._newest_since_switch = -1        # the newest step the active one delivered since

    @property
    def failover_wall(self) -> float:
        """Return the wall time [s] an estimate may be missing before failover: max(K T, 0.5 s)."""
        return max(self.timeout_periods * self.period, MIN_FAILOVER_WALL)

    @property
    def caught_up(self) -> bool:
        """Return whether the active observer has answered the step it was switched in at."""
        return not self._switches or self._newest_since_switch >= self._switch_step

    def behind(self) -> str:
        """Return how far the active observer is behind its switch step, in words."""
        if self.caught_up:
            return "caught up"
        newest = self._newest_since_switch
        if newest < 0:
            return f"no estimate since the switch at step {self._switch_step}"
        lag = self._switch_step - newest
        return (f"its newest estimate is of step {newest}, {lag} steps "
                f"({lag * self.period:.3f} s) behind the switch at step {self._switch_step}")

    # --- swaps
    def plan(self, target: str, swap_at: float, observers: set[str], last_step: int) -> int | None:
        """
        Plan a swap to `target` at sim time `swap_at` [s].

        `swap_at` < 0: the step after `last_step`, the last one commanded. Returns its step, None
        if `target` is already active. Raises ValueError (the reason, one line) if `target` is not
        among `observers` or the time is past.
        """
        if target == self.active:
            return None
        if target not in observers:
            raise ValueError(f"no observer node '{target}' offers '{self.topic}'; on the graph: "
                             f"{', '.join(sorted(observers)) or 'none'}")
        step = int(round(swap_at / self.period)) if swap_at >= 0 else last_step + 1
        if step <= last_step:
            raise ValueError(f"swap_at {swap_at:g} s is already past "
                             f"(sim time {last_step * self.period:g} s)")
        self._schedule = sorted(self._schedule + [(step, target)])
        return step

    def swap_due(self, step: int) -> bool:
        """Return a planned swap is due at `step` (then call `scheduled`)."""
        return bool(self._schedule) and self._schedule[0][0] <= step

    def scheduled(self, step: int, now: float, observers: set[str]) -> list[Switch]:
        """
        Return the planned swaps due at `step`, in order.

        A swap to the active observer is dropped.
        """
        switches = []
        while self.swap_due(step):
            s, name = self._schedule.pop(0)
            switch = self._switch(name, max(s, step), "scheduled swap", now, observers)
            switches += [switch] if switch is not None else []
        return switches

    def activated(self, name: str, now: float) -> None:
        """
        Observer `name` confirmed its activation (its lifecycle service answered) at `now` [s].

        If it is the active one and has not delivered yet, its grace starts again: a shadow with a
        backlog takes the request in turn, after the messages queued before it.
        """
        if name == self.active and not self._active_seen:
            self._switch_wall = max(self._switch_wall, now)

    # --- estimates and failover
    def delivered(self, source: str, step: int, now: float) -> bool:
        """Return an estimate of `step` from observer `source`; True if it is the active one's."""
        if source != self.active:
            return False                      # a shadow or a just-deactivated observer
        self._active_seen = True
        self._last_estimate_wall = now
        self._latest_estimate_step = max(self._latest_estimate_step, step)
        self._newest_since_switch = max(self._newest_since_switch, step)
        self.safe_state = False
        return True

    def step_complete(self) -> None:
        """Every input of a step is in (the lockstep wait for an estimate is over)."""
        self._waiting_since = None

    def failover_step(self, now: float, waiting: Sequence[int] = (),
                      measured_step: int | None = None) -> int | None:
        """
        Return the step to fail over at now, or None.

        Lockstep: `waiting`, the steps that have every input but the estimate; realtime:
        `measured_step`, the newest measurement's step.
        """
        in_grace = not self._switches or now - self._switch_wall < ACTIVATION_GRACE
        if not self._active_seen and in_grace:
            return None        # not armed: a start-up failure is the launcher's to report
        if self.mode == "lockstep":
            if not waiting:
                self._waiting_since = None
                return None
            if self._waiting_since is None:
                self._waiting_since = now
                return None
            if now - self._waiting_since < self.failover_wall:
                return None
            # still delivering (older steps: a shadow's backlog after a swap) is late, not failed;
            # a swap's target that has not caught up yet may be silent for longer
            heard = max(self._switch_wall, self._last_estimate_wall or self._switch_wall)
            silence = (self.failover_wall if self.caught_up
                       else max(self.failover_wall, CATCH_UP_WALL))
            return min(waiting) if now - heard >= silence else None
        if measured_step is None:
            return None
        if measured_step - self._latest_estimate_step <= self.timeout_periods:
            return None
        heard = self._switch_wall if self._last_estimate_wall is None else self._last_estimate_wall
        silent = now - heard
        return measured_step if silent >= self.failover_wall else None

    def fail_over(self, step: int, now: float, observers: set[str]) -> Switch | SafeState:
        """
        Return the active observer failed at `step`.

        Switch to the first standby among `observers`, else the safe state.
        """
        self._waiting_since = None
        standby = sorted(observers - {self.active})
        if standby:
            reason = f"failover: no estimate from '{self.active}'"
            if not self.caught_up:
                reason += f", which did not catch up ({self.behind()})"
            switch = self._switch(standby[0], step, reason, now, observers)
            assert switch is not None        # the standby is never the active one
            return switch
        entered, self.safe_state = not self.safe_state, True
        return SafeState(step, entered)

    def recover(self, observers: set[str], step: int, now: float) -> Switch | None:
        """In the safe state, switch to an observer that is on the graph again, from `step`."""
        standby = sorted(observers - {self.active})
        if not (self.safe_state and standby):
            return None
        reason = "failover: an observer is available again"
        return self._switch(standby[0], step, reason, now, observers)

    def _switch(self, name: str, step: int, reason: str, now: float,
                observers: set[str]) -> Switch | None:
        old = self.active
        if name == old:
            return None
        self.active = name
        self.safe_state = False
        self._waiting_since = None
        self._active_seen = False
        self._switch_wall = now
        self._switch_step = step
        self._newest_since_switch = -1
        self._switches += 1
        failover = reason.startswith("failover")
        event = (f"step {step} (t = {step * self.period:.3f} s): {old or 'none'} -> {name} "
                 f"({reason})")
        (self.failovers if failover else self.swaps).append(event)
        return Switch(activate=name, deactivate=old if old and old in observers else None,
                      step=step, event=event, failover=failover)
