from setuptools import setup

package_name = "coop_batch"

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
    description="In-process batch runner (the nodes' cores without DDS), batch bags and sweeps (local or Dask).",
    license="Apache-2.0",
    entry_points={"console_scripts": ["batch = coop_batch.batch_cli:main"]},
)
