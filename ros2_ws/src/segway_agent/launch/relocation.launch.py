"""Start the hazard-relocation graph: world, observation station and agent.

    ros2 launch segway_agent relocation.launch.py
    ros2 launch segway_agent relocation.launch.py flood_type:=E flood_speed:=0.5 size:=64 seed:=3
    ros2 launch segway_agent relocation.launch.py namespace:=robot1 lockstep:=true
    ros2 launch segway_agent relocation.launch.py params_file:=my.yaml use_rviz:=true
    ros2 launch segway_agent relocation.launch.py --show-args        # every argument

Every parameter of the three nodes is a launch argument of the same name (the agent's ``seed``
is ``agent_seed``), derived from the nodes' declarations (segway_agent.nodes.declarations, which
takes the scenario settings from hazard_sim.scenario). An argument left empty keeps the value of
``params_file`` (default: the installed config/relocation.yaml, every parameter at its node's
default). An unknown argument stops the launch naming it; a node that exits (a bad value, a
crash) ends the launch. ``use_sim_time:=true`` makes the world publish /clock and every node use
it. Then fail and restore the sensors by hand (add the namespace if you gave one):

    ros2 topic pub --once /sensor_failure hazard_msgs/msg/SensorFailure "{failed: true}"
    ros2 topic pub --once /sensor_failure hazard_msgs/msg/SensorFailure "{failed: false}"
"""

import difflib
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import (DeclareLaunchArgument, OpaqueFunction, SetEnvironmentVariable,
                            Shutdown)
from launch.substitutions import EnvironmentVariable, LaunchConfiguration
from launch_ros.actions import Node

from segway_agent.nodes.declarations import GRAPH

SHARE = get_package_share_directory("segway_agent")
PACKAGES = {"world": "hazard_sim", "station": "hazard_sim", "agent": "segway_agent"}
RVIZ_TOPICS = ("map", "flood", "safe_zone", "pose", "goal", "trail", "plan", "phase")


def _argument_names():
    """``{launch argument: (node, setting)}``; a name two nodes share is ``<node>_<name>`` for
    all but the world."""
    seen, out = set(), {}
    for node, settings in GRAPH.items():
        for s in settings:
            arg = s.name if s.name not in seen else f"{node}_{s.name}"
            seen.add(s.name)
            out[arg] = (node, s)
    return out


ARGUMENTS = _argument_names()
OWN = {
    "namespace": ("", "namespace of the nodes and their topics (e.g. robot1)"),
    "params_file": (os.path.join(SHARE, "config", "relocation.yaml"),
                    "ROS 2 params file for all three nodes; arguments given here override it"),
    "use_sim_time": ("false", "every node on /clock, which the world publishes (tick / tick_rate)"),
    "use_rviz": ("false", "also start RViz with the installed config (needs rviz2)"),
}


def _bool(arg, text):
    low = text.strip().lower()
    if low not in ("true", "false", "1", "0"):
        raise RuntimeError(f"launch argument {arg} must be true or false, got {text!r}")
    return low in ("true", "1")


def _convert(arg, setting, text):
    """The launch argument's text as the parameter's type, checked against its declaration."""
    kind = setting.kind
    if kind is bool:
        value = _bool(arg, text)
    elif kind is str:
        value = text
    else:
        try:
            value = int(text) if kind is int else float(text)
        except ValueError:
            want = "an integer" if kind is int else "a number"
            raise RuntimeError(f"launch argument {arg} must be {want}, got {text!r}") from None
    try:
        return setting.check(value, where=arg)
    except ValueError as exc:
        raise RuntimeError(f"launch argument {exc}") from None


def _setup(context):
    given = context.launch_configurations
    unknown = sorted(set(given) - set(ARGUMENTS) - set(OWN))
    if unknown:
        hints = []
        for u in unknown:
            close = difflib.get_close_matches(u, list(ARGUMENTS) + list(OWN), n=1)
            hints.append(f"{u!r}" + (f" (did you mean {close[0]!r}?)" if close else ""))
        raise RuntimeError(f"unknown launch argument(s): {', '.join(hints)}; "
                           f"see: ros2 launch segway_agent relocation.launch.py --show-args")
    overrides = {node: {} for node in GRAPH}
    for arg, (node, s) in ARGUMENTS.items():
        text = given.get(arg, "")
        if text != "":
            overrides[node][s.name] = _convert(arg, s, text)
    sim_time = _bool("use_sim_time", given["use_sim_time"])
    if sim_time:
        overrides["world"].setdefault("publish_clock", True)
    ns = given["namespace"]
    params_file = given["params_file"]
    if not os.path.isfile(params_file):
        raise RuntimeError(f"params_file {params_file!r}: no such file")
    actions = []
    for node in GRAPH:
        actions.append(Node(
            package=PACKAGES[node], executable=node, name=node, namespace=ns, output="screen",
            parameters=[params_file, {**overrides[node], "use_sim_time": sim_time}],
            on_exit=Shutdown(reason=f"the {node} node exited")))
    if _bool("use_rviz", given["use_rviz"]):
        prefix = "/" + ns.strip("/") if ns.strip("/") else ""
        actions.append(Node(
            package="rviz2", executable="rviz2", name="rviz2", namespace=ns, output="log",
            arguments=["-d", os.path.join(SHARE, "rviz", "relocation.rviz")],
            parameters=[{"use_sim_time": sim_time}],
            remappings=[(f"/{t}", f"{prefix}/{t}") for t in RVIZ_TOPICS] if prefix else []))
    return actions


def generate_launch_description():
    args = []
    for arg, (node, s) in ARGUMENTS.items():
        default = s.default if not isinstance(s.default, bool) else str(s.default).lower()
        args.append(DeclareLaunchArgument(
            arg, default_value="",
            description=f"{node}: {s.describe()} (node default {default!r}; empty = from params_file)"))
    args += [DeclareLaunchArgument(name, default_value=d, description=desc)
             for name, (d, desc) in OWN.items()]
    return LaunchDescription([
        # DDS stays on this machine unless the caller already chose otherwise
        SetEnvironmentVariable("ROS_AUTOMATIC_DISCOVERY_RANGE",
                               EnvironmentVariable("ROS_AUTOMATIC_DISCOVERY_RANGE",
                                                   default_value="LOCALHOST")),
        *args,
        OpaqueFunction(function=_setup),
    ])
