from glob import glob

from setuptools import Distribution, find_packages, setup

# The build_scripts command setuptools uses (its module moved between versions).
build_scripts = Distribution().get_command_class("build_scripts")

PACKAGE = "sdf_rotation_ros"


class BuildScripts(build_scripts):
    """Copy bin/ and write the interpreter into the launchers' ``@PYTHON@``: a launcher is
    a bash script (see bin/attitude_sim), whose first line setuptools leaves alone."""

    def copy_scripts(self):
        outfiles, updated = super().copy_scripts()
        for path in outfiles:
            with open(path, encoding="utf-8") as fh:
                text = fh.read()
            if "@PYTHON@" in text:
                with open(path, "w", encoding="utf-8") as fh:
                    fh.write(text.replace("@PYTHON@", self.executable))
        return outfiles, updated


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "bench"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/examples", glob("examples/*.yaml")),
        (f"share/{PACKAGE}/examples/campaign", glob("examples/campaign/*.yaml")),
        (f"share/{PACKAGE}/examples/scenarios", glob("examples/scenarios/*.json")),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
    ],
    install_requires=["setuptools"],
    # the compiled batch kernel of Monte Carlo campaigns (core/kernel_numba.py); without
    # it the kernel runs its numpy backend, same results
    extras_require={"compiled": ["numba>=0.59"]},
    zip_safe=True,
    maintainer="sdf_rotation_ros developers",
    maintainer_email="dev@sdf-rotation-ros.invalid",
    description="Spacecraft attitude dynamics simulator node for ROS 2 (HIL testing).",
    license="Apache-2.0",
    tests_require=["pytest"],
    # attitude_sim is a launcher that holds SIGINT/SIGTERM from the process's first instant
    # (bin/attitude_sim); the monitor is a plain console script.
    scripts=["bin/attitude_sim"],
    cmdclass={"build_scripts": BuildScripts},
    entry_points={
        "console_scripts": [
            f"attitude_monitor = {PACKAGE}.entry:attitude_monitor",
            f"record = {PACKAGE}.entry:record",
            f"propagate = {PACKAGE}.entry:propagate",
            f"plot = {PACKAGE}.entry:plot",
            f"reindex = {PACKAGE}.entry:reindex",
            f"montecarlo = {PACKAGE}.entry:montecarlo",
        ],
    },
)
