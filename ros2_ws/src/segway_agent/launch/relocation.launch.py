"""Start the hazard-relocation graph: world, observation station and agent.

    ros2 launch segway_agent relocation.launch.py
    ros2 launch segway_agent relocation.launch.py flood_type:=E size:=64 density:=dense seed:=3
    ros2 launch segway_agent relocation.launch.py namespace:=robot1 lockstep:=true

Then fail and restore the sensors by hand (add the namespace if you gave one):

    ros2 topic pub --once /sensor_failure hazard_msgs/msg/SensorFailure "{failed: true}"
    ros2 topic pub --once /sensor_failure hazard_msgs/msg/SensorFailure "{failed: false}"

The agent's phase is on /phase (latched); RViz shows /map, /flood and /safe_zone
(nav_msgs/OccupancyGrid, frame "map") and /pose.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, SetEnvironmentVariable
from launch.substitutions import EnvironmentVariable, LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

# argument: (default, type, description); each becomes the parameter of the same name. The
# agent gets the station's arguments too: its Q-tables must match the station vector.
WORLD_ARGS = {
    "size": ("32", int, "benchmark map side [cells]"),
    "density": ("sparse", str, "sparse or dense"),
    "map_index": ("0", int, "benchmark map 0-9"),
    "map_file": ("", str, "a .map file instead of a benchmark map"),
    "flood_type": ("A", str, "A central, B top-right, C bottom-right ping, D linear front, E random pings"),
    "spread": ("euclidean", str, "euclidean or geodesic"),
    "seed": ("0", int, "seed of the flood and the start/safe pair"),
    "pair_index": ("0", int, "standard (start, safe point) pair 0-99, -1 = from the seed"),
    "lockstep": ("false", bool, "one tick per agent command instead of real time"),
    "tick_rate": ("5.0", float, "real-time ticks per second [Hz]"),
    "max_steps": ("0", int, "episode step limit [ticks], 0 = 2 * (width + height)"),
    "publish_clock": ("false", bool, "publish /clock"),
}
STATION_ARGS = {"regions": ("2", int, "station regions per side"),
                "forecast": ("8", int, "station forecast horizon [ticks]")}
AGENT_ARGS = {"qtable": ("", str, "Q-table file for the Insurance phase ('' = the shipped one)"),
              "boarding_ticks": ("0", int, "ticks to take the passenger aboard")}


def _params(spec):
    return {name: ParameterValue(LaunchConfiguration(name), value_type=typ)
            for name, (_, typ, _) in spec.items()}


def generate_launch_description():
    args = [DeclareLaunchArgument(name, default_value=default, description=desc)
            for spec in (WORLD_ARGS, STATION_ARGS, AGENT_ARGS)
            for name, (default, _, desc) in spec.items()]
    args.append(DeclareLaunchArgument("namespace", default_value="",
                                      description="namespace of the three nodes and their topics"))
    ns = LaunchConfiguration("namespace")
    return LaunchDescription([
        # DDS stays on this machine unless the caller already chose otherwise
        SetEnvironmentVariable("ROS_AUTOMATIC_DISCOVERY_RANGE",
                               EnvironmentVariable("ROS_AUTOMATIC_DISCOVERY_RANGE",
                                                   default_value="LOCALHOST")),
        *args,
        Node(package="hazard_sim", executable="world", name="world", namespace=ns,
             output="screen", parameters=[_params(WORLD_ARGS)]),
        Node(package="hazard_sim", executable="station", name="station", namespace=ns,
             output="screen", parameters=[_params(STATION_ARGS)]),
        Node(package="segway_agent", executable="agent", name="agent", namespace=ns,
             output="screen", parameters=[_params({**AGENT_ARGS, **STATION_ARGS})]),
    ])
