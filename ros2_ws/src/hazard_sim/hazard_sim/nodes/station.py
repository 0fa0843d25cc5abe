"""``ros2 run hazard_sim station``: the observation station.

Listens to the world's ``flood_forecast`` (latched, once per episode) and ``flood_state`` (every
tick), and broadcasts ``hazard_regions`` (hazard_msgs/HazardRegions): per region of a k x k
partition, FLOODED now, FORECAST within ``forecast`` ticks, or CLEAR. It publishes on every new
tick (so a lockstep graph stays deterministic) and re-broadcasts the latest vector at ``rate``
Hz, its own rate. This is the only global information the robot keeps when its sensors fail.
"""

from __future__ import annotations

import sys
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node

from hazard_msgs.msg import FloodForecast, FloodState, HazardRegions

from ..sensors import ObservationStation
from . import convert
from .qos import LATCHED, STREAM
from .runner import spin_node


class StationNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("station", **kwargs)
        self.declare_parameter("regions", 2, ParameterDescriptor(
            description="k: the map is split into k x k regions",
            integer_range=[IntegerRange(from_value=1, to_value=64, step=1)]))
        self.declare_parameter("forecast", 8, ParameterDescriptor(
            description="forecast horizon [ticks]",
            integer_range=[IntegerRange(from_value=0, to_value=100000, step=1)]))
        self.declare_parameter("rate", 10.0, ParameterDescriptor(
            description="re-broadcast rate [Hz]",
            floating_point_range=[FloatingPointRange(from_value=0.1, to_value=1000.0, step=0.0)]))
        self.station: ObservationStation | None = None
        self.episode = 0
        self.last: HazardRegions | None = None
        self._pending_state: FloodState | None = None
        self.pub = self.create_publisher(HazardRegions, "hazard_regions", STREAM)
        self.create_subscription(FloodForecast, "flood_forecast", self._on_forecast, LATCHED)
        self.create_subscription(FloodState, "flood_state", self._on_state, STREAM)
        self.create_timer(1.0 / self.get_parameter("rate").value, self._rebroadcast)

    def _on_forecast(self, msg: FloodForecast) -> None:
        k = self.get_parameter("regions").value
        st = ObservationStation((msg.height, msg.width), k, self.get_parameter("forecast").value)
        st.prepare(convert.arrival_from_msg(msg.arrival, msg.width, msg.height))
        self.station, self.episode = st, msg.episode
        self.get_logger().info(f"episode {msg.episode}: forecast for a {msg.width}x{msg.height} map, "
                               f"{k}x{k} regions")
        if self._pending_state is not None and self._pending_state.episode == msg.episode:
            self._on_state(self._pending_state)

    def _on_state(self, msg: FloodState) -> None:
        if self.station is None or msg.episode != self.episode:
            self._pending_state = msg  # the forecast of that episode has not arrived yet
            return
        self._pending_state = None
        out = HazardRegions(header=msg.header, episode=msg.episode, tick=msg.tick,
                            regions_per_side=self.station.k, forecast_ticks=self.station.forecast)
        out.regions = self.station.vector(msg.tick).tobytes()
        self.last = out
        self.pub.publish(out)

    def _rebroadcast(self) -> None:
        if self.last is not None:
            self.pub.publish(self.last)


def main(args=None) -> int:
    return spin_node(StationNode, "station: bad parameter", args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
