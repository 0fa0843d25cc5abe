"""Run the whole node graph (world, station, agent) in one process on an executor.

The nodes talk over real DDS topics exactly as separate processes do; a *driver* node plays the
operator: it fails (and optionally restores) the robot's sensors on ``sensor_failure`` at set
ticks, and records what the graph says (phases, ticks, the robot's path, frames for a GIF).
This is what the main job (``segway_agent demo``) and the integration tests use; the launch
file starts the same three nodes as separate processes.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import OccupancyGrid
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from hazard_msgs.msg import AgentPhase, EpisodeOutcome, FloodState, SensorFailure
from hazard_sim import render
from hazard_sim.grid import HAZARD, OBSTACLE
from hazard_sim.nodes.common import convert
from hazard_sim.nodes.common.qos import LATCHED, LATCHED_LOG, STREAM
from hazard_sim.nodes.station import StationNode
from hazard_sim.nodes.world import WorldNode

from .agent import AgentNode

PHASE_NAMES = {AgentPhase.PERCEPTION: "PERCEPTION", AgentPhase.ACTION: "ACTION",
               AgentPhase.INSURANCE: "INSURANCE", AgentPhase.SUCCEEDED: "SUCCEEDED",
               AgentPhase.FAILED: "FAILED"}
OUTCOME_NAMES = {EpisodeOutcome.RUNNING: "RUNNING", EpisodeOutcome.SUCCEEDED: "SUCCEEDED",
                 EpisodeOutcome.FAILED: "FAILED", EpisodeOutcome.TIMED_OUT: "TIMED_OUT"}


@dataclass
class GraphRecord:
    phases: list[tuple[int, str, str, str]] = field(default_factory=list)  # tick, from, to, reason
    outcome: str = "RUNNING"
    outcome_reason: str = ""
    ticks: int = 0
    path: list[tuple[int, int]] = field(default_factory=list)
    frames: list[np.ndarray] = field(default_factory=list)
    failure_published_at: list[tuple[int, float]] = field(default_factory=list)  # tick, wall time
    phase_received_at: list[tuple[str, float]] = field(default_factory=list)
    tick_times: list[float] = field(default_factory=list)  # perf_counter at each complete tick
    interrupted: bool = False  # Ctrl-C (or a shutdown) ended the run early
    bag: dict | None = None  # what the recorder wrote (path, messages per topic), if recording

    @property
    def phase_sequence(self) -> list[str]:
        seq = []
        for _, _, to, _ in self.phases:
            if not seq or seq[-1] != to:
                seq.append(to)
        return seq


class Driver(Node):
    """The operator: fails/restores sensors at ticks; records the run."""

    def __init__(self, fail_at: int | None, restore_at: int | None, record_frames: bool = False,
                 on_tick: Callable[["Driver", int], None] | None = None, immediate: bool = False,
                 **kwargs) -> None:
        """immediate: publish each failure/restore (tick 0: "now") when the world reaches its
        tick, as an operator would, instead of scheduling it for the exact tick up front."""
        super().__init__("driver", **kwargs)
        self.immediate = immediate
        self.fail_at, self.restore_at = fail_at, restore_at
        self.record = GraphRecord()
        self.record_frames = record_frames
        self.on_tick = on_tick
        self.map = self.safe = self.flood = None
        self.resolution = 1.0
        self.agent_cell = None
        self._pending: dict[tuple[int, int], dict] = {}
        self._shown = None
        self._scheduled = False
        self._sent: set = set()
        self.pub_fail = self.create_publisher(SensorFailure, "sensor_failure", STREAM)
        self.create_subscription(OccupancyGrid, "map", self._on_map, LATCHED)
        self.create_subscription(OccupancyGrid, "safe_zone",
                                 lambda m: setattr(self, "safe", convert.grid_mask(m)), LATCHED)
        self.create_subscription(OccupancyGrid, "flood", self._on_flood, LATCHED)
        self.create_subscription(PoseStamped, "pose", self._on_pose, STREAM)
        self.create_subscription(FloodState, "flood_state", self._on_state, STREAM)
        self.create_subscription(AgentPhase, "phase", self._on_phase, LATCHED_LOG)
        self.create_subscription(EpisodeOutcome, "outcome", self._on_outcome, LATCHED_LOG)
        self.done = False
        self.phase_done = False

    def codes(self) -> np.ndarray | None:
        """The cell codes of the last complete tick (FREE/OBSTACLE/HAZARD), or None."""
        if self.map is None or self.flood is None:
            return None
        c = np.where(self.map, OBSTACLE, 0).astype(np.uint8)
        c[self.flood] = HAZARD
        return c

    def _on_map(self, m):
        self.map = convert.grid_mask(m)
        self.resolution = m.info.resolution

    # A tick's messages share one header stamp; a tick is complete once its flood_state, flood
    # grid and pose are all in, whatever order they arrived in.
    def _on_flood(self, m):
        self._collect(m.header.stamp, flood=convert.grid_mask(m))

    def _on_pose(self, m):
        self._collect(m.header.stamp, pose=m)

    def _on_state(self, m: FloodState) -> None:
        self.record.ticks = max(self.record.ticks, m.tick)
        if self.immediate:
            for tick, failed in ((self.fail_at, True), (self.restore_at, False)):
                if tick is not None and m.tick >= tick and (tick, failed) not in self._sent:
                    self._sent.add((tick, failed))
                    self.record.failure_published_at.append((m.tick, time.perf_counter()))
                    self.pub_fail.publish(SensorFailure(failed=failed, reason=f"operator at tick {m.tick}"))
        elif not self._scheduled:
            # schedule on the first tick seen: the agent applies each at its exact tick, so a
            # lockstep run is deterministic
            self._scheduled = True
            for tick, failed in ((self.fail_at, True), (self.restore_at, False)):
                if tick is None:
                    continue
                what = "fail" if failed else "restored"
                self.record.failure_published_at.append((tick, time.perf_counter()))
                self.pub_fail.publish(SensorFailure(failed=failed, tick=int(tick),
                                                    reason=f"operator: sensors {what} at tick {tick}"))
        self._collect(m.header.stamp, tick=m.tick)

    def _collect(self, stamp, **items) -> None:
        key = (stamp.sec, stamp.nanosec)
        d = self._pending.setdefault(key, {})
        d.update(items)
        if not {"tick", "pose", "flood"} <= d.keys():
            return
        for k in [k for k in self._pending if k <= key]:
            del self._pending[k]
        if self.map is None or d["tick"] == self._shown:
            return  # a lockstep heartbeat re-sent a tick already shown
        self._shown = d["tick"]
        self.record.tick_times.append(time.perf_counter())
        self.flood = d["flood"]
        self.agent_cell = convert.pose_cell(d["pose"], self.map.shape[0], self.resolution)
        self.record.path.append(self.agent_cell)
        if self.record_frames and self.safe is not None:
            codes = self.codes()
            cell = render.default_cell(codes.shape[1], codes.shape[0])
            self.record.frames.append(render.rgb(codes, self.safe, self.agent_cell, None, cell,
                                                 trail=self.record.path))
        if self.on_tick is not None:
            self.on_tick(self, d["tick"])

    def _on_phase(self, m: AgentPhase) -> None:
        name = PHASE_NAMES.get(m.phase, str(m.phase))
        self.record.phases.append((m.tick, PHASE_NAMES.get(m.previous, "?"), name, m.reason))
        self.record.phase_received_at.append((name, time.perf_counter()))
        if m.phase in (AgentPhase.SUCCEEDED, AgentPhase.FAILED):
            self.phase_done = True

    def _on_outcome(self, m: EpisodeOutcome) -> None:
        self.record.outcome = OUTCOME_NAMES.get(m.status, str(m.status))
        self.record.outcome_reason = m.reason
        if m.status != EpisodeOutcome.RUNNING:
            self.record.ticks = m.tick
            self.done = True


def params(d: dict) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in d.items()]


def run_graph(world: dict | None = None, agent: dict | None = None, station: dict | None = None,
              fail_at: int | None = None, restore_at: int | None = None, timeout: float = 120.0,
              record_frames: bool = False, on_tick=None, context=None,
              immediate: bool = False, record: str | None = None,
              stop: Callable[[], bool] | None = None) -> GraphRecord:
    """Start the three nodes and a driver in this process, spin until the episode ends and the
    agent reports a terminal phase (or ``timeout`` seconds), and return the record. Needs
    ``rclpy.init()`` to have been called (on ``context``). The world runs one episode (lockstep
    and no loop unless ``world`` says otherwise). ``record``: also record every topic of the
    graph to this MCAP file (see :mod:`segway_agent.nodes.recorder`). ``stop``: polled between
    spins; True ends the run early (Ctrl-C), as does a shutdown of the context."""
    world = {"lockstep": True, "loop": False, **(world or {})}
    kw = {"context": context} if context is not None else {}
    nodes = []
    executor = SingleThreadedExecutor(**kw)
    try:
        driver = Driver(fail_at, restore_at, record_frames, on_tick, immediate, **kw)
        nodes.append(driver)
        recorder = None
        if record is not None:
            from .recorder import BagRecorder
            recorder = BagRecorder(record, **kw)
            nodes.append(recorder)
        nodes.append(StationNode(parameter_overrides=params(station or {}), **kw))
        nodes.append(AgentNode(parameter_overrides=params(agent or {}), **kw))
        # the world last: its first messages find everyone listening (the latched ones would anyway)
        nodes.append(WorldNode(parameter_overrides=params(world), **kw))
        for n in nodes:
            executor.add_node(n)
        end = time.monotonic() + timeout
        grace = None
        try:
            while time.monotonic() < end:
                if stop is not None and stop():
                    raise KeyboardInterrupt
                executor.spin_once(timeout_sec=0.05)
                if driver.done and driver.phase_done:
                    break
                if driver.done and grace is None:
                    grace = time.monotonic() + 2.0
                if grace is not None and time.monotonic() > grace:
                    break
            if recorder is not None:
                for _ in range(5):  # the last messages of the episode
                    executor.spin_once(timeout_sec=0.02)
        except (KeyboardInterrupt, ExternalShutdownException):
            driver.record.interrupted = True  # Ctrl-C: return what ran so far
        if recorder is not None:
            driver.record.bag = recorder.close()
        return driver.record
    finally:
        for n in nodes:
            executor.remove_node(n)
            n.destroy_node()
        executor.shutdown()
