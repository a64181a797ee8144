#!/usr/bin/env bash
# Bootstrap the coop_annr workspace, idempotently:
#   * with a system ROS 2 Jazzy (/opt/ros/jazzy/setup.bash): source it, make a .venv that sees the
#     system site-packages and add only the pure-Python tools (never touches system files);
#   * otherwise: create .venv, install the pinned ROS 2 Jazzy wheels and tools, fix the wheels'
#     CMake exports (scripts/fix_cmake_exports.py);
#   * then colcon build, but only when a package source changed since the last build.
# A re-run with nothing changed takes a couple of seconds.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
VENV="$ROOT/.venv"
PY_BASE="${PYTHON:-python3}"

log() { printf '[bootstrap] %s\n' "$*"; }

hash_of() { cat "$@" | sha256sum | cut -d' ' -f1; }

if [ -f /opt/ros/jazzy/setup.bash ]; then
  MODE=system
else
  MODE=wheels
fi

# ---- 0. System tools for `graph --hosts netns` (issue #14): iproute2 (ip, tc) and iptables -----------------
# Installed from the distribution's packages when we run as root and they are missing; otherwise named, and the
# netns mode and its tests say why they cannot run. Never fatal: everything else works without them.
need=()
command -v ip >/dev/null 2>&1 || need+=(iproute2)
command -v iptables >/dev/null 2>&1 || need+=(iptables)
if [ "${#need[@]}" -gt 0 ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    log "installing ${need[*]} (apt-get; for --hosts netns)"
    DEBIAN_FRONTEND=noninteractive timeout 300 apt-get install -y -q "${need[@]}" >/dev/null 2>&1 \
      || { timeout 300 apt-get update -q >/dev/null 2>&1 && DEBIAN_FRONTEND=noninteractive timeout 300 \
           apt-get install -y -q "${need[@]}" >/dev/null 2>&1; } \
      || log "could not install ${need[*]}: --hosts netns will be unavailable"
  else
    log "missing ${need[*]} (Debian packages); --hosts netns needs them and root"
  fi
fi

# ---- 1. Python environment -------------------------------------------------------------
if [ "$MODE" = system ]; then
  set +u; source /opt/ros/jazzy/setup.bash; set -u
  REQ_FILES=(requirements-system.txt)
  VENV_ARGS=(--system-site-packages)
else
  REQ_FILES=(requirements.txt requirements-py.txt)
  VENV_ARGS=()
fi
REQ_HASH="$MODE-$(hash_of "${REQ_FILES[@]}")"
if [ ! -x "$VENV/bin/python" ]; then
  log "creating $VENV ($MODE mode)"
  "$PY_BASE" -m venv "${VENV_ARGS[@]}" "$VENV"
fi
if [ "$(cat "$VENV/.coop_req_hash" 2>/dev/null || true)" != "$REQ_HASH" ]; then
  log "installing pinned requirements: ${REQ_FILES[*]} (first run: a few minutes)"
  "$VENV/bin/python" -m pip install --disable-pip-version-check -q --upgrade pip 2>&1 | grep -v 'is ignored' || true
  "$VENV/bin/python" -m pip install --disable-pip-version-check -q $(printf -- '-r %s ' "${REQ_FILES[@]}") 2>&1 \
    | { grep -v "is ignored: it is neither a file nor a directory" || true; }
  test "${PIPESTATUS[0]}" -eq 0
  if [ "$MODE" = wheels ]; then
    "$VENV/bin/python" scripts/fix_cmake_exports.py "$VENV"
  fi
  echo "$REQ_HASH" > "$VENV/.coop_req_hash"
else
  log "requirements up to date ($MODE mode)"
fi

# ---- 2. Build environment --------------------------------------------------------------
export PATH="$VENV/bin:$PATH"
export VIRTUAL_ENV="$VENV"
if [ "$MODE" = wheels ]; then
  export CMAKE_PREFIX_PATH="$VENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
  export AMENT_PREFIX_PATH="$VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
fi

# ---- 3. colcon build when sources changed ------------------------------------------------
SRC_HASH="$(find src colcon.meta -type f -not -path '*/__pycache__/*' -not -name '*.pyc' -print0 | sort -z \
  | xargs -0 sha256sum | sha256sum | cut -d' ' -f1)-$REQ_HASH"
if [ -f install/setup.bash ] && [ "$(cat install/.coop_src_hash 2>/dev/null || true)" = "$SRC_HASH" ]; then
  log "build up to date"
else
  log "colcon build"
  # src/tf2_msgs is a fallback (the wheels have no tf2_msgs): never built where a real one exists (a system Jazzy)
  SKIP=()
  if "$VENV/bin/python" -c "import os, sys, tf2_msgs
sys.exit(os.path.realpath(tf2_msgs.__file__).startswith(os.path.realpath('install') + os.sep))" 2>/dev/null; then
    SKIP=(--packages-skip tf2_msgs)
    log "a real tf2_msgs is installed: the fallback src/tf2_msgs is not built"
  fi
  # colcon reads colcon.meta from the workspace root via --metas.
  colcon --log-base log build --base-paths src --metas colcon.meta ${SKIP[@]+"${SKIP[@]}"} \
    --cmake-args "-DPython3_EXECUTABLE=$VENV/bin/python" -DBUILD_TESTING=OFF \
    --event-handlers console_cohesion- summary+ 2>&1 | tail -n 20
  test "${PIPESTATUS[0]}" -eq 0
  # byte-compile what colcon installed: its install step skips that under PYTHONDONTWRITEBYTECODE, and then every
  # node start would compile each module of the workspace again (about 0.1-0.2 s of CPU per process)
  "$VENV/bin/python" -m compileall -q install >/dev/null
  # compile the numba kernels ahead of time into one extension per package (coop_common.aot, about a minute once
  # per build), so that a node starts without loading numba; if that fails, into numba's cache instead, not in the
  # first node or test
  if ! bash scripts/with_env.sh python -m coop_common.aot coop_plant_sim coop_annr_controller; then
    log "could not compile the kernels ahead of time: the nodes load numba and its cache"
    bash scripts/with_env.sh env COOP_AOT=0 python scripts/warm_numba.py || log "could not warm the numba cache"
  fi
  echo "$SRC_HASH" > install/.coop_src_hash
fi
log "ready ($MODE mode): run commands through scripts/with_env.sh"
