"""``ros2 run segway_agent agent``: the robot's phase machine (see :mod:`segway_agent.phases`).

Subscribes (relative names): ``map``, ``safe_zone``, ``flood``, ``pose``, ``goal`` (the Action
phase's full observation), ``proximity``, ``sonar``, ``hazard_regions`` (what Insurance keeps),
``flood_state`` (the tick), ``outcome`` and ``sensor_failure`` (hazard_msgs/SensorFailure).
Publishes ``cmd_move`` (hazard_msgs/MoveCommand) once per world tick and ``phase``
(hazard_msgs/AgentPhase, latched) on every transition.

In INSURANCE the node stops reading pose, map and flood, and acts greedily on its Q-tables
(``qtable`` parameter; empty = the table shipped for the default scenario) over the key built
from the proximity grid, sonar and station vector, exactly as ``HazardWorld.key()`` builds it.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import OccupancyGrid
from rcl_interfaces.msg import IntegerRange, ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.node import Node

from hazard_msgs.msg import (AgentPhase, EpisodeOutcome, FloodState, HazardRegions, MoveCommand,
                             ProximityGrid, SensorFailure, SonarRanges)
from hazard_sim.grid import HAZARD, OBSTACLE
from hazard_sim.nodes import convert
from hazard_sim.nodes.qos import LATCHED, STREAM
from hazard_sim.nodes.runner import spin_node
from hazard_sim.sensors import SensorConfig, observation_key

from ..phases import Phase, PhaseMachine, Transition
from ..policies import AStarPolicy, LearnedPolicy
from ..qtable import QTableError, load_learner
from ..qtable import observation_meta

DEFAULT_QTABLE = Path(__file__).resolve().parent.parent / "data" / "default_qtable.npz"


def _int(desc, lo, hi):
    return ParameterDescriptor(description=desc, integer_range=[IntegerRange(from_value=lo, to_value=hi, step=1)])


class AgentNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("agent", **kwargs)
        self.declare_parameter("qtable", "", ParameterDescriptor(
            description="Q-table file for the Insurance phase ('' = the shipped default)"))
        self.declare_parameter("window", 8, _int("expected proximity window side [cells]", 1, 64))
        self.declare_parameter("regions", 2, _int("expected station regions per side", 1, 64))
        self.declare_parameter("sonar_range", 8, _int("expected sonar cap [cells]", 1, 255))
        self.declare_parameter("forecast", 8, _int("expected station horizon [ticks]", 0, 100000))
        self.declare_parameter("boarding_ticks", 0, _int("ticks to take the passenger aboard", 0, 100000))
        self.declare_parameter("astar_margin", 0, _int("A* safety margin [cells]", 0, 64))
        self.declare_parameter("seed", 0, _int("seed for tie-breaking", 0, 2**31 - 1))
        p = self.get_parameter
        path = p("qtable").value or str(DEFAULT_QTABLE)
        self.sensors = SensorConfig(window=p("window").value, sonar_range=p("sonar_range").value,
                                    regions=p("regions").value, forecast=p("forecast").value)
        learner, meta = load_learner(path, expect_observation=observation_meta(self.sensors))
        self.learner_policy = LearnedPolicy(learner)
        self.astar = AStarPolicy(forecast=False, margin=p("astar_margin").value, seed=p("seed").value)
        self.machine = PhaseMachine(boarding_ticks=p("boarding_ticks").value)
        self.get_logger().info(f"Insurance policy: {meta['learner']} Q-tables from {path} "
                               f"({meta.get('n_states', '?')} states)")

        self.latest: dict[str, object] = {}
        self.scheduled: list[tuple[int, bool, str]] = []  # (tick, failed, reason)
        self.episode = 0
        self.acted_tick = -1
        self._mismatch_logged = False
        self.pub_cmd = self.create_publisher(MoveCommand, "cmd_move", STREAM)
        self.pub_phase = self.create_publisher(AgentPhase, "phase", LATCHED)
        for name, typ, qos in (("map", OccupancyGrid, LATCHED), ("safe_zone", OccupancyGrid, LATCHED),
                               ("flood", OccupancyGrid, LATCHED), ("goal", PoseStamped, LATCHED),
                               ("pose", PoseStamped, STREAM), ("proximity", ProximityGrid, STREAM),
                               ("sonar", SonarRanges, STREAM), ("hazard_regions", HazardRegions, STREAM),
                               ("flood_state", FloodState, STREAM)):
            self.create_subscription(typ, name, self._store(name), qos)
        self.create_subscription(EpisodeOutcome, "outcome", self._on_outcome, LATCHED)
        self.create_subscription(SensorFailure, "sensor_failure", self._on_failure, STREAM)
        self._publish(Transition(Phase.PERCEPTION, Phase.PERCEPTION, "waiting for a hazard signal", 0))

    # --- inputs ------------------------------------------------------------------------------
    def _store(self, name):
        def cb(msg):
            self.latest[name] = msg
            if name in ("map", "safe_zone"):
                self.latest.pop(name + "_array", None)
            self._maybe_act()
        return cb

    @property
    def tick(self) -> int:
        st = self.latest.get("flood_state")
        return -1 if st is None else st.tick

    def _on_failure(self, msg: SensorFailure) -> None:
        if msg.tick > max(self.tick, 0):
            self.scheduled.append((msg.tick, msg.failed, msg.reason))
            self.scheduled.sort(key=lambda e: e[0])
            self.get_logger().info(f"sensor {'failure' if msg.failed else 'restore'} scheduled "
                                   f"for tick {msg.tick}")
            return
        self._apply_failure(msg.failed, max(self.tick, 0), msg.reason)
        self._maybe_act()

    def _apply_failure(self, failed: bool, tick: int, reason: str) -> None:
        t = self.machine.on_sensor_failure(failed, tick, reason)
        if t is not None:
            self._publish(t)
        else:
            self.get_logger().info(f"sensor {'failure' if failed else 'restore'} noted in phase "
                                   f"{self.machine.phase.name}")

    def _on_outcome(self, msg: EpisodeOutcome) -> None:
        if msg.status == EpisodeOutcome.RUNNING:
            if msg.episode != self.episode:  # a new episode: back to Perception
                if self.episode:
                    self.machine.reset()
                    self.astar.reset()
                    self.scheduled.clear()
                    self._publish(Transition(Phase.PERCEPTION, Phase.PERCEPTION,
                                             f"episode {msg.episode}: waiting for a hazard signal", 0))
                self.episode = msg.episode
                self.acted_tick = -1
            return
        t = self.machine.on_outcome(msg.status == EpisodeOutcome.SUCCEEDED, msg.tick, msg.reason)
        if t is not None:
            self._publish(t)

    def _publish(self, t: Transition) -> None:
        msg = AgentPhase(phase=int(t.phase), previous=int(t.previous), reason=t.reason, tick=t.tick)
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = "map"
        self.pub_phase.publish(msg)
        if t.phase == t.previous:
            self.get_logger().info(f"phase {t.phase.name} (tick {t.tick}): {t.reason}")
        else:
            self.get_logger().info(f"phase {t.previous.name} -> {t.phase.name} (tick {t.tick}): {t.reason}")

    # --- acting ------------------------------------------------------------------------------
    def _same_tick(self, *names) -> bool:
        st = self.latest.get("flood_state")
        if st is None:
            return False
        for n in names:
            m = self.latest.get(n)
            if m is None:
                return False
            if hasattr(m, "tick"):
                if m.tick != st.tick or getattr(m, "episode", st.episode) != st.episode:
                    return False
            elif m.header.stamp != st.header.stamp:
                return False
        return True

    def _array(self, name) -> np.ndarray:
        key = name + "_array"
        if key not in self.latest:
            self.latest[key] = convert.grid_array(self.latest[name])
        return self.latest[key]

    def _maybe_act(self) -> None:
        phase = self.machine.phase
        t = self.tick
        if phase.terminal or t < 0 or t == self.acted_tick:
            return
        st = self.latest["flood_state"]
        if st.episode != self.episode:
            return
        while self.scheduled and self.scheduled[0][0] <= t:
            _, failed, reason = self.scheduled.pop(0)
            self._apply_failure(failed, t, reason)
            phase = self.machine.phase
            if phase.terminal:
                return
        if phase == Phase.PERCEPTION:
            if not self._same_tick("hazard_regions"):
                return
            tr = self.machine.on_regions(bytes(self.latest["hazard_regions"].regions), t)
            if tr is None:
                self._command(MoveCommand.STAY, t)
                return
            self._publish(tr)
            phase = self.machine.phase
        if phase == Phase.ACTION:
            if not self._same_tick("pose", "flood") or "map" not in self.latest or "safe_zone" not in self.latest:
                return
            obst = self._array("map") > 50
            safe = self._array("safe_zone") > 50
            codes = np.where(obst, OBSTACLE, 0).astype(np.uint8)
            codes[convert.grid_array(self.latest["flood"]) > 50] = HAZARD
            cell = convert.pose_cell(self.latest["pose"], codes.shape[0], self.latest["map"].info.resolution)
            goal = None
            if "goal" in self.latest:
                goal = convert.pose_cell(self.latest["goal"], codes.shape[0], self.latest["map"].info.resolution)
            self._command(self.astar.act_full(codes, cell, safe, goal, None, t), t)
        elif phase == Phase.INSURANCE:
            if not self._same_tick("proximity", "sonar", "hazard_regions"):
                return
            prox, son, reg = (self.latest[n] for n in ("proximity", "sonar", "hazard_regions"))
            if (prox.size != self.sensors.window or reg.regions_per_side != self.sensors.regions
                    or son.max_range != self.sensors.sonar_range):
                if not self._mismatch_logged:
                    self._mismatch_logged = True
                    self.get_logger().error(
                        f"observation does not match the Q-tables: window {prox.size}, regions "
                        f"{reg.regions_per_side}, sonar range {son.max_range} (tables: window "
                        f"{self.sensors.window}, regions {self.sensors.regions}, sonar range "
                        f"{self.sensors.sonar_range}); staying put")
                self._command(MoveCommand.STAY, t)
                return
            key = observation_key(bytes(prox.cells), (son.north, son.east, son.south, son.west),
                                  bytes(reg.regions))
            self._command(self.learner_policy.act_key(key), t)

    def _command(self, action: int, tick: int) -> None:
        self.acted_tick = tick
        msg = MoveCommand(action=int(action), tick=tick)
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub_cmd.publish(msg)


def main(args=None) -> int:
    return spin_node(AgentNode, "agent", args,
                     errors=(ParameterException, ValueError, QTableError))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
