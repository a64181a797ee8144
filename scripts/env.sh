# Source this file (bash) to enter the built coop_annr workspace in your shell:
#   source scripts/env.sh
_COOP_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [ -f /opt/ros/jazzy/setup.bash ]; then
  source /opt/ros/jazzy/setup.bash
else
  export CMAKE_PREFIX_PATH="$_COOP_ROOT/.venv${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
  export AMENT_PREFIX_PATH="$_COOP_ROOT/.venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
fi
export VIRTUAL_ENV="$_COOP_ROOT/.venv"
export PATH="$_COOP_ROOT/.venv/bin:$PATH"
if [ -f "$_COOP_ROOT/install/setup.bash" ]; then
  source "$_COOP_ROOT/install/setup.bash"
fi
# The analysis CLIs (coop_bag, batch) are ament_python executables in lib/<pkg>; put them on PATH.
export PATH="$_COOP_ROOT/install/coop_analysis/lib/coop_analysis:$_COOP_ROOT/install/coop_batch/lib/coop_batch:$_COOP_ROOT/install/coop_bringup/lib/coop_bringup:$PATH"
# Fast DDS: the one-host profile (src/coop_common/config/fastdds.xml): UDPv4 on the loopback alone, no shared memory
# (a restarted controller is never left deaf), and 100 ms writer heartbeats, so nodes exit as soon as their last
# messages are acknowledged instead of after up to 3 s. A profile you set yourself is left alone.
if [ -z "${FASTRTPS_DEFAULT_PROFILES_FILE:-}${FASTDDS_DEFAULT_PROFILES_FILE:-}" ]; then
  export FASTRTPS_DEFAULT_PROFILES_FILE="$_COOP_ROOT/src/coop_common/config/fastdds.xml"
fi
# BLAS on one thread: the cores' matrices are 3x3 to 6x6, and an OpenBLAS worker thread only adds wake-ups and
# polls for a while after each call (a real-time loop must not wait on it). A value you set yourself is left alone.
export OPENBLAS_NUM_THREADS="${OPENBLAS_NUM_THREADS:-1}"
# No ros2cli (the wheels): a small `ros2` that does `ros2 run <pkg> <exe>` and `ros2 bag info` (scripts/shim/ros2).
if ! command -v ros2 >/dev/null 2>&1; then
  export PATH="$_COOP_ROOT/scripts/shim:$PATH"
fi
unset _COOP_ROOT
