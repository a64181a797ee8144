from glob import glob
from setuptools import setup

package_name = "coop_plant_sim"

setup(
    name=package_name,
    version="0.1.0",
    packages=[package_name],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml") + glob("config/*.xml")),
    ],
    install_requires=["setuptools"],
    tests_require=["pytest"],     # colcon test runs the package tests with pytest
    zip_safe=True,
    maintainer="coop_annr maintainers",
    maintainer_email="maintainers@coop-annr.example.org",
    description="Plant simulator: two planar 3R arms rigidly holding a disc (stiff grasp springs).",
    license="Apache-2.0",
    entry_points={"console_scripts": ["sim = coop_plant_sim.sim_node:main",
                                      "tracker = coop_plant_sim.tracker_node:main"]},
)
