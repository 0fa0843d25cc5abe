from glob import glob

from setuptools import find_packages, setup

package_name = "segway_agent"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["data/*.npz", "data/*.md", "data/*.json", "py.typed"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
        ("share/" + package_name + "/rviz", glob("rviz/*.rviz")),
    ],
    install_requires=["setuptools", "numpy"],
    zip_safe=True,
    tests_require=["pytest"],  # colcon test runs test/ with pytest (the ament linters)
    maintainer="hazard-relocation maintainers",
    maintainer_email="maintainers@hazard-relocation.dev",
    description="A* planner, Double Q-learning, training/evaluation tools and the ROS 2 agent node",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "agent = segway_agent.nodes.agent:main",
            "demo = segway_agent.cli.demo:main",
            "evaluate = segway_agent.cli.evaluate:main",
            "train = segway_agent.cli.train:main",
            "benchmark = segway_agent.cli.benchmark:main",
            "tune = segway_agent.cli.tune:main",
            "flood_speed = segway_agent.cli.flood_speed:main",
        ],
    },
)
