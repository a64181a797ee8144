from glob import glob
from setuptools import setup

package_name = "coop_analysis"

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
    description="MCAP recorder node, bag analysis CLI and in-process batch runner for coop_annr.",
    license="Apache-2.0",
    entry_points={"console_scripts": [
        "recorder = coop_analysis.recorder_node:main",
        "viewer = coop_analysis.viewer_node:main",
        "coop_bag = coop_analysis.cli:main",
        "batch = coop_analysis.batch_cli:main",
    ]},
)
