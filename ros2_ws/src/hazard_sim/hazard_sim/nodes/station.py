"""``ros2 run hazard_sim station``: the observation station.

Listens to the world's ``flood_forecast`` (latched, once per episode) and ``flood_state`` (every
tick), and broadcasts ``hazard_regions`` (hazard_msgs/HazardRegions): per region of a k x k
partition, FLOODED now, FORECAST within ``forecast`` ticks, or CLEAR. It publishes on every new
tick (so a lockstep graph stays deterministic) and re-broadcasts the latest vector at ``rate``
Hz, its own rate. This is the only global information the robot keeps when its sensors fail.
For RViz it also publishes ``forecast_front`` (visualization_msgs/MarkerArray, latched): the
cells the water reaches within the forecast horizon, at a new tick at most 11 times a second
(every tick of a world at 10 Hz; and at tick 0): hundreds of cubes a tick on a 256x256 map
cost more than the rest of the station's tick in a fast lockstep graph.
An episode is named by the world's ``(run_id, episode)``, so a restarted world is a new one.
``regions``, ``forecast`` and ``rate`` take effect at once (``ros2 param set``).
"""

from __future__ import annotations

import sys
import time

from nav_msgs.msg import OccupancyGrid
from rclpy.node import Node
from visualization_msgs.msg import MarkerArray

from hazard_msgs.msg import FloodForecast, FloodState, HazardRegions

from ..sensors import ObservationStation
from .common import convert, params
from .common.declarations import STATION
from .common.qos import LATCHED, STREAM
from .common.runner import spin_node

PARAMETERS = {s.name: s for s in STATION}
FRONT_PERIOD = 0.09  # [s] forecast_front at most this often (RViz only; every tick up to 11 Hz)


class StationNode(Node):
    def __init__(self, **kwargs) -> None:
        self._in_code_overrides = params.in_code(kwargs)
        super().__init__("station", **kwargs)
        self.add_on_set_parameters_callback(lambda ps: params.check(PARAMETERS, ps))
        params.declare(self, STATION)
        self.station: ObservationStation | None = None
        self.key: tuple[str, int] | None = None  # (run_id, episode) of the forecast
        self.forecast_msg: FloodForecast | None = None
        self.last: HazardRegions | None = None
        self.last_state: FloodState | None = None
        self._pending_state: FloodState | None = None
        self.pub = self.create_publisher(HazardRegions, "hazard_regions", STREAM)
        self.pub_front = self.create_publisher(MarkerArray, "forecast_front", LATCHED)
        self.arrival = None  # the episode's arrival field [ticks], row 0 north
        self._front_tick = -1  # the tick of the last forecast_front published
        self._front_sent = -1e9  # [s, monotonic] when
        self._resolution: float | None = None  # [m] from the world's map (markers only)
        self.create_subscription(OccupancyGrid, "map",
                                 lambda m: setattr(self, "_resolution", m.info.resolution), LATCHED)
        self.create_subscription(FloodForecast, "flood_forecast", self._on_forecast, LATCHED)
        self.create_subscription(FloodState, "flood_state", self._on_state, STREAM)
        self.timer = None
        self._make_timer()
        self.add_post_set_parameters_callback(self._after_set)

    def p(self, name):
        return self.get_parameter(name).value

    def _make_timer(self) -> None:
        if self.timer is not None:
            self.destroy_timer(self.timer)
        self.timer = self.create_timer(1.0 / self.p("rate"), self._rebroadcast)

    def _after_set(self, params_) -> None:
        names = sorted(p.name for p in params_)
        if "rate" in names:
            self._make_timer()
        if {"regions", "forecast"} & set(names) and self.forecast_msg is not None:
            self._prepare(self.forecast_msg)
            if self.last_state is not None:
                self._on_state(self.last_state)
        self.get_logger().info(f"parameters {names} take effect now")

    def _prepare(self, msg: FloodForecast) -> None:
        k = self.p("regions")
        st = ObservationStation((msg.height, msg.width), k, self.p("forecast"))
        self.arrival = convert.arrival_from_msg(msg.arrival, msg.width, msg.height)
        st.prepare(self.arrival)
        self.station = st

    def _on_forecast(self, msg: FloodForecast) -> None:
        self.forecast_msg = msg
        self._prepare(msg)
        self.key = (msg.run_id, msg.episode)
        self._front_tick = -1
        self.last = None  # never re-broadcast a vector of another episode
        k = self.p("regions")
        self.get_logger().info(f"episode {msg.episode}: forecast for a {msg.width}x{msg.height} "
                               f"map, {k}x{k} regions")
        pending = self._pending_state
        if pending is not None and (pending.run_id, pending.episode) == self.key:
            self._on_state(pending)

    def _on_state(self, msg: FloodState) -> None:
        if self.station is None or (msg.run_id, msg.episode) != self.key:
            self._pending_state = msg  # the forecast of that episode has not arrived yet
            return
        self._pending_state = None
        self.last_state = msg
        out = HazardRegions(header=msg.header, episode=msg.episode, tick=msg.tick,
                            regions_per_side=self.station.k, forecast_ticks=self.station.forecast)
        out.regions = self.station.vector(msg.tick).tobytes()
        self.last = out
        self.pub.publish(out)
        now = time.monotonic()
        if msg.tick != self._front_tick and (  # a re-sent tick changes nothing
                msg.tick == 0 or self._front_tick < 0 or now - self._front_sent >= FRONT_PERIOD):
            self._front_tick, self._front_sent = msg.tick, now
            self.pub_front.publish(convert.front_marker(msg.header, 1.0 if self._resolution is None
                                                        else self._resolution, self.arrival,
                                                        msg.tick, self.station.forecast))

    def _rebroadcast(self) -> None:
        if self.last is not None:
            self.pub.publish(self.last)


HELP = __doc__ + "\nParameters (--ros-args -p name:=value):\n"


def main(args=None) -> int:
    return spin_node(StationNode, "station", args,
                     help=HELP + params.help_text(STATION))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
