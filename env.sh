# Source me (bash): activates .venv and the catkin workspace built by `make demo` / `make test`.
#   source env.sh
_hybrid_vs_root="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")" && pwd)"
if [ ! -f "$_hybrid_vs_root/.ws/devel/setup.bash" ] || [ ! -x "$_hybrid_vs_root/.venv/bin/python" ]; then
  echo "env.sh: run 'make test' or 'make demo' first (no .ws/devel or .venv yet)" >&2
  return 1 2>/dev/null || exit 1
fi
# shellcheck disable=SC1091
source "$_hybrid_vs_root/.ws/devel/setup.bash"
# shellcheck disable=SC1091
source "$_hybrid_vs_root/.venv/bin/activate"
# ROS 1 has no authentication: stay on loopback unless the user chose an address.
if [ -z "${ROS_IP:-}" ] && [ -z "${ROS_HOSTNAME:-}" ]; then
  export ROS_HOSTNAME=localhost
fi
export ROS_MASTER_URI="${ROS_MASTER_URI:-http://localhost:11311}"
export PYTHONUNBUFFERED=1
unset _hybrid_vs_root
