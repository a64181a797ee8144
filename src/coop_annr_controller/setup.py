from glob import glob
from setuptools import setup

package_name = "coop_annr_controller"

setup(
    name=package_name,
    version="0.1.0",
    packages=[package_name],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    tests_require=["pytest"],     # colcon test runs the package tests with pytest
    zip_safe=True,
    maintainer="coop_annr maintainers",
    maintainer_email="maintainers@coop-annr.example.org",
    description="Per-arm ANNR controller (Xu et al. 2018, Eqs. 11-25) with PID (Eq. 39) and ERC (Eq. 40) baselines.",
    license="Apache-2.0",
    entry_points={"console_scripts": ["controller = coop_annr_controller.controller_node:main"]},
)
