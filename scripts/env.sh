# Source this file (bash) to get the intuphys environment in the current shell:
#   . scripts/env.sh
# It needs scripts/setup.sh to have run (every make target does that first).
_intuphys_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export PATH="$_intuphys_root/.venv/bin:$PATH"
# colcon's setup.bash fails under `set -u` (COLCON_TRACE unbound): relax it here.
case $- in *u*) _intuphys_u=1; set +u;; *) _intuphys_u=0;; esac
. "$_intuphys_root/ros_ws/install/setup.bash"
[ "$_intuphys_u" = 1 ] && set -u
# The venv prefix is the ROS prefix; tools that read the ament index need it too.
export AMENT_PREFIX_PATH="${AMENT_PREFIX_PATH:+$AMENT_PREFIX_PATH:}$_intuphys_root/.venv"
# DDS discovery stays on this host unless the user asked for something else.
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export INTUPHYS_ROOT="$_intuphys_root"
unset _intuphys_root _intuphys_u
