from setuptools import setup

package_name = "coop_bringup"

setup(
    name=package_name,
    version="0.1.0",
    packages=[package_name],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    tests_require=["pytest"],     # colcon test runs the package tests with pytest
    zip_safe=True,
    maintainer="coop_annr maintainers",
    maintainer_email="maintainers@coop-annr.example.org",
    description="Starts a whole coop_annr graph as processes (graph), optionally one network host per node (netns).",
    license="Apache-2.0",
    entry_points={"console_scripts": ["graph = coop_bringup.graph:main", "progress = coop_bringup.progress:main"]},
)
