from setuptools import find_packages, setup

package_name = "hazard_sim"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["py.typed"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools", "numpy"],
    extras_require={"gym": ["gymnasium>=1.0"], "render": ["pillow"]},
    zip_safe=True,
    tests_require=["pytest"],  # colcon test runs test/ with pytest (the ament linters)
    maintainer="hazard-relocation maintainers",
    maintainer_email="maintainers@hazard-relocation.dev",
    description="Hazard simulation engine: city grid, floods, sensors, Gymnasium env, ROS 2 nodes",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "hazard_tool = hazard_sim.cli:main",
            "station = hazard_sim.nodes.station:main",
            "world = hazard_sim.nodes.world:main",
        ],
    },
)
