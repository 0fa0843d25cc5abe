"""Record the graph's topics as an MCAP bag (rosbag2's default storage in Jazzy).

``BagRecorder`` subscribes to every topic of one graph with raw (CDR-serialized) callbacks and
writes them with the ``mcap`` package, in rosbag2's layout: profile ``ros2``, one schema per
type with encoding ``ros2msg`` (the ``.msg`` text and its dependencies, as ``ros2 bag record``
stores them, read from the installed packages' ``share/<pkg>/msg``), message encoding ``cdr``,
log and publish times in nanoseconds of the recorder's clock (sim time under
``use_sim_time:=true``). ``ros2 bag info``, ``ros2 bag play`` and Foxglove read it; so do
``mcap_ros2.reader.read_ros2_messages`` and :func:`read_bag` below.

The file is written atomically when the recorder is closed.
"""

from __future__ import annotations

import importlib
import io
import os
import re
from collections import Counter
from pathlib import Path as FsPath

from rclpy.node import Node

from hazard_sim.fileio import atomic_write_bytes
from hazard_sim.nodes.common.qos import LATCHED_LOG, STREAM

#: The graph's topics (relative names) and types; latched ones are recorded with LATCHED_LOG QoS
#: (the last message on joining, and every live one after: a bag keeps every phase change).
TOPICS = {
    "map": ("nav_msgs/msg/OccupancyGrid", True),
    "safe_zone": ("nav_msgs/msg/OccupancyGrid", True),
    "goal": ("geometry_msgs/msg/PoseStamped", True),
    "flood": ("nav_msgs/msg/OccupancyGrid", True),
    "trail": ("nav_msgs/msg/Path", True),
    "plan": ("nav_msgs/msg/Path", True),
    "flood_forecast": ("hazard_msgs/msg/FloodForecast", True),
    "outcome": ("hazard_msgs/msg/EpisodeOutcome", True),
    "phase": ("hazard_msgs/msg/AgentPhase", True),
    "flood_state": ("hazard_msgs/msg/FloodState", False),
    "proximity": ("hazard_msgs/msg/ProximityGrid", False),
    "sonar": ("hazard_msgs/msg/SonarRanges", False),
    "pose": ("geometry_msgs/msg/PoseStamped", False),
    "hazard_regions": ("hazard_msgs/msg/HazardRegions", False),
    "cmd_move": ("hazard_msgs/msg/MoveCommand", False),
    "markers": ("visualization_msgs/msg/MarkerArray", True),
    "forecast_front": ("visualization_msgs/msg/MarkerArray", True),
    "sensor_failure": ("hazard_msgs/msg/SensorFailure", False),
}
PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
              "int32", "uint32", "int64", "uint64", "string", "wstring"}
SEPARATOR = "=" * 80


def _msg_file(pkg: str, name: str) -> FsPath:
    """``share/<pkg>/msg/<name>.msg`` in the first prefix of AMENT_PREFIX_PATH that has it."""
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        path = FsPath(prefix) / "share" / pkg / "msg" / f"{name}.msg"
        if prefix and path.is_file():
            return path
    raise FileNotFoundError(f"{pkg}/msg/{name}.msg not found under AMENT_PREFIX_PATH (source the "
                            f"workspace's setup first)")


def _dependencies(text: str, pkg: str) -> list[str]:
    deps = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        typ = re.split(r"\s+", line, maxsplit=1)[0]
        base = re.sub(r"(\[.*\]|<=\d+)$", "", typ)
        base = re.sub(r"<=\d+", "", base)
        if base in PRIMITIVES:  # also constants (uint8 N=0)
            continue
        if base == "Header":
            deps.append("std_msgs/Header")
        elif "/" in base:
            deps.append(base.replace("/msg/", "/"))
        else:
            deps.append(f"{pkg}/{base}")
    return deps


def message_definition(type_name: str) -> str:
    """rosbag2's ``ros2msg`` schema text for ``pkg/msg/Name``: its ``.msg`` file, then every
    type it depends on, each after a line of 80 ``=`` and ``MSG: pkg/Name``."""
    pkg, _, name = type_name.split("/")
    top = _msg_file(pkg, name).read_text()
    parts, seen, todo = [top.rstrip("\n")], set(), _dependencies(top, pkg)
    while todo:
        dep = todo.pop(0)
        if dep in seen:
            continue
        seen.add(dep)
        dpkg, dname = dep.split("/")
        text = _msg_file(dpkg, dname).read_text()
        parts.append(f"{SEPARATOR}\nMSG: {dep}\n{text.rstrip(chr(10))}")
        todo += _dependencies(text, dpkg)
    return "\n".join(parts) + "\n"


def _message_class(type_name: str):
    """``pkg/msg/Name`` -> the Python message class (what rosidl_runtime_py.get_message does)."""
    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


class BagRecorder(Node):
    """Subscribes to :data:`TOPICS` (in this node's namespace) and writes ``path`` on
    :meth:`close`."""

    def __init__(self, path: str | FsPath, **kwargs) -> None:
        super().__init__("recorder", **kwargs)
        from mcap.writer import CompressionType, Writer
        self.path = FsPath(path)
        self._buf = io.BytesIO()
        self._writer = Writer(self._buf, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros2", library="hazard-relocation recorder")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._seq = Counter()
        self._closed = None
        for rel, (type_name, latched) in TOPICS.items():
            topic = self.resolve_topic_name(rel)
            if type_name not in self._schemas:
                self._schemas[type_name] = self._writer.register_schema(
                    name=type_name, encoding="ros2msg",
                    data=message_definition(type_name).encode())
            self._channels[topic] = self._writer.register_channel(
                topic=topic, message_encoding="cdr", schema_id=self._schemas[type_name])
            self.create_subscription(_message_class(type_name), topic, self._cb(topic),
                                     LATCHED_LOG if latched else STREAM, raw=True)

    def _cb(self, topic: str):
        channel = self._channels[topic]

        def write(data: bytes) -> None:
            if self._closed is not None:
                return
            now = self.get_clock().now().nanoseconds
            self._seq[topic] += 1
            self._writer.add_message(channel_id=channel, log_time=now, publish_time=now,
                                     data=bytes(data), sequence=self._seq[topic])
        return write

    def close(self) -> dict:
        """Finish the file (atomically written); returns ``{"path", "messages": {topic: n}}``."""
        if self._closed is None:
            self._writer.finish()
            atomic_write_bytes(self.path, self._buf.getvalue())
            self._closed = {"path": str(self.path), "messages": dict(self._seq)}
        return self._closed


def read_bag(path: str | FsPath):
    """Yield ``(topic, ros message, log_time_ns)`` from an MCAP bag, decoded with
    ``mcap_ros2`` from the schemas stored in the file (no ROS type support needed)."""
    from mcap_ros2.reader import read_ros2_messages
    for m in read_ros2_messages(str(path)):
        yield m.channel.topic, m.ros_msg, m.log_time_ns
