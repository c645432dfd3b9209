from glob import glob

from setuptools import find_packages, setup

PACKAGE = "sdf_rotation_ros"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "bench"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/examples", glob("examples/*.yaml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="sdf_rotation_ros developers",
    maintainer_email="dev@sdf-rotation-ros.invalid",
    description="Spacecraft attitude dynamics simulator node for ROS 2 (HIL testing).",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            f"attitude_sim = {PACKAGE}.entry:attitude_sim",
            f"attitude_monitor = {PACKAGE}.entry:attitude_monitor",
            f"record = {PACKAGE}.entry:record",
            f"propagate = {PACKAGE}.entry:propagate",
            f"plot = {PACKAGE}.entry:plot",
        ],
    },
)
