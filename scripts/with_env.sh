#!/usr/bin/env bash
# Run a command inside the built workspace: the venv (wheels) or /opt/ros/jazzy, plus install/setup.bash.
# Usage: scripts/with_env.sh <command> [args...]
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
exec "$@"
