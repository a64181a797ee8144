from glob import glob
from setuptools import setup

package_name = "coop_common"

setup(
    name=package_name,
    version="0.1.0",
    packages=[package_name],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.xml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="coop_annr maintainers",
    maintainer_email="maintainers@coop-annr.example.org",
    description="The contract every coop_annr node shares: topics, timing, paper defaults, parameters, runtime.",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={"console_scripts": ["coop_key = coop_common.auth:main"]},
)
