"""The agent's phase machine (the report's Method section), as plain Python.

::

    PERCEPTION --hazard signal, passenger aboard--> ACTION <--sensors restored-- INSURANCE
                                                      |  ---sensors failed--->     |
    any non-terminal --episode ends--> SUCCEEDED | FAILED (terminal)

* PERCEPTION: the robot waits for a hazard signal (any region of the station's vector not
  CLEAR), then takes ``boarding_ticks`` ticks to take the passenger aboard.
* ACTION: A* on the full observation (map, flood, pose), replanning as the flood grows.
* INSURANCE: the sensors failed; the learned policy drives on the proximity grid, sonar and
  station vector only. A failure during PERCEPTION is remembered: the robot leaves PERCEPTION
  straight into INSURANCE.

The sensors belong to the robot, not to an episode: a failure (or restore) that arrives after an
episode ended is remembered too, and ``reset(keep_sensors=True)`` starts the next episode with
it. ``history`` keeps the last :data:`HISTORY` transitions only.

Each change is a :class:`Transition` with its reason; the ROS node publishes and logs them.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from enum import IntEnum


class Phase(IntEnum):
    """Values match ``hazard_msgs/AgentPhase``."""

    PERCEPTION = 0
    ACTION = 1
    INSURANCE = 2
    SUCCEEDED = 3
    FAILED = 4

    @property
    def terminal(self) -> bool:
        return self in (Phase.SUCCEEDED, Phase.FAILED)


@dataclass(frozen=True)
class Transition:
    phase: Phase
    previous: Phase
    reason: str
    tick: int


HISTORY = 1000  # transitions kept in PhaseMachine.history (a long failure storm stays bounded)


class PhaseMachine:
    def __init__(self, boarding_ticks: int = 0) -> None:
        if not isinstance(boarding_ticks, int) or boarding_ticks < 0:
            raise ValueError(f"boarding_ticks must be an int >= 0, got {boarding_ticks!r}")
        self.boarding_ticks = boarding_ticks
        self.reset()

    def reset(self, keep_sensors: bool = False) -> None:
        """A new episode: back to PERCEPTION. ``keep_sensors``: the sensors stay as they are
        (failed or not); otherwise they work again."""
        self.phase = Phase.PERCEPTION
        if not keep_sensors:
            self.sensors_failed = False
        self.signal_tick: int | None = None
        self.history: deque[Transition] = deque(maxlen=HISTORY)

    def _go(self, phase: Phase, reason: str, tick: int) -> Transition:
        t = Transition(phase, self.phase, reason, tick)
        self.phase = phase
        self.history.append(t)
        return t

    def on_regions(self, regions, tick: int) -> Transition | None:
        """The station's vector at ``tick``; in PERCEPTION it may start the relocation."""
        if self.phase != Phase.PERCEPTION:
            return None
        if self.signal_tick is None:
            hot = [i for i, v in enumerate(regions) if v]
            if not hot:
                return None
            self.signal_tick = tick
            self._signal_regions = hot
        if tick - self.signal_tick < self.boarding_ticks:
            return None
        why = f"hazard signal from the station (regions {self._signal_regions}), passenger aboard"
        if self.sensors_failed:
            return self._go(Phase.INSURANCE, why + "; sensors already failed", tick)
        return self._go(Phase.ACTION, why, tick)

    def on_sensor_failure(self, failed: bool, tick: int, reason: str = "") -> Transition | None:
        """Sensors fail (``failed``) or come back; the transition it causes, if any. In a
        terminal phase it is only remembered (for the next episode)."""
        self.sensors_failed = failed
        if self.phase.terminal:
            return None
        note = f": {reason}" if reason else ""
        if failed and self.phase == Phase.ACTION:
            return self._go(Phase.INSURANCE, "sensor failure" + note, tick)
        if not failed and self.phase == Phase.INSURANCE:
            return self._go(Phase.ACTION, "sensors restored" + note, tick)
        return None

    def on_outcome(self, succeeded: bool, tick: int, reason: str) -> Transition | None:
        if self.phase.terminal:
            return None
        return self._go(Phase.SUCCEEDED if succeeded else Phase.FAILED, reason, tick)
