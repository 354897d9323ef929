# shellcheck shell=bash
# Source this file (bash) to use the project's environment in the current shell:
#
#   source scripts/env.sh
#
# It brings the virtual environment .venv/ (ROS 2 pip wheels, the cores' libraries,
# the sub-* commands) and the colcon workspace install/ (sub_interfaces, the node
# executables, the ament index), in that order.  Run scripts/setup.sh first.
# Safe to source twice, and from scripts running with `set -euo pipefail`: colcon's
# install/setup.bash reads unset variables, so nounset is lifted around it and restored.

_sub_env_root="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")/.." && pwd)"
if [ ! -f "$_sub_env_root/.venv/local_setup.sh" ] || [ ! -f "$_sub_env_root/install/setup.bash" ]; then
  echo "scripts/env.sh: $_sub_env_root is not set up (no .venv/local_setup.sh or install/setup.bash); run scripts/setup.sh" >&2
  unset _sub_env_root
  return 1 2>/dev/null || exit 1
fi
case "$-" in *u*) _sub_env_nounset=1; set +u ;; *) _sub_env_nounset=0 ;; esac
. "$_sub_env_root/.venv/local_setup.sh"
# COLCON_TRACE etc. are read unguarded by colcon's scripts.
. "$_sub_env_root/install/setup.bash"
if [ "$_sub_env_nounset" = 1 ]; then set -u; fi
unset _sub_env_root _sub_env_nounset
