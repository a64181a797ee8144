# rosdep keys for the Python libraries coop_annr needs that have no key in ros/rosdistro's rosdep files
# (they come from PyPI). Add this file to rosdep once, then `rosdep install` resolves every package.xml:
#   echo "yaml file://$PWD/rosdep/coop_annr.yaml" | sudo tee /etc/ros/rosdep/sources.list.d/50-coop_annr.list
#   rosdep update && rosdep install --from-paths src --ignore-src -y
# python3-numpy, python3-scipy, python3-yaml, python3-matplotlib and python3-pytest are rosdistro keys.
python3-numba-pip:
  debian:
    pip:
      packages: [numba]
  ubuntu:
    pip:
      packages: [numba]
python3-mcap-pip:
  debian:
    pip:
      packages: [mcap]
  ubuntu:
    pip:
      packages: [mcap]
python3-mcap-ros2-support-pip:
  debian:
    pip:
      packages: [mcap-ros2-support]
  ubuntu:
    pip:
      packages: [mcap-ros2-support]
python3-rosbags-pip:
  debian:
    pip:
      packages: [rosbags]
  ubuntu:
    pip:
      packages: [rosbags]
python3-dask-pip:
  debian:
    pip:
      packages: [dask]
  ubuntu:
    pip:
      packages: [dask]
python3-distributed-pip:
  debian:
    pip:
      packages: [distributed]
  ubuntu:
    pip:
      packages: [distributed]
python3-pyarrow-pip:
  debian:
    pip:
      packages: [pyarrow]
  ubuntu:
    pip:
      packages: [pyarrow]
python3-foxglove-sdk-pip:
  debian:
    pip:
      packages: [foxglove-sdk]
  ubuntu:
    pip:
      packages: [foxglove-sdk]
python3-mujoco-pip:
  debian:
    pip:
      packages: [mujoco-core]
  ubuntu:
    pip:
      packages: [mujoco-core]
