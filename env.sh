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
# ROS 1 has no authentication: stay on loopback unless the user chose an address. roscpp's
# XML-RPC server binds every interface whatever ROS_HOSTNAME says, so on loopback the
# package's bind shim is preloaded too (src/native/loopback_bind.c).
if [ -z "${ROS_IP:-}" ] && [ -z "${ROS_HOSTNAME:-}" ]; then
  export ROS_HOSTNAME=localhost
fi
_hybrid_vs_shim="$_hybrid_vs_root/.ws/devel/lib/libhybrid_vs_loopback.so"
_hybrid_vs_rest="$(printf '%s' "${LD_PRELOAD:-}" | tr ':' '\n' | grep -v -x -F "$_hybrid_vs_shim" | paste -sd: -)"
case "${ROS_HOSTNAME:-}:${ROS_IP:-}" in
  localhost:*|127.*|:127.*|:::1)
    if [ -f "$_hybrid_vs_shim" ]; then _hybrid_vs_rest="$_hybrid_vs_shim${_hybrid_vs_rest:+:$_hybrid_vs_rest}"; fi ;;
esac
if [ -n "$_hybrid_vs_rest" ]; then export LD_PRELOAD="$_hybrid_vs_rest"; else unset LD_PRELOAD; fi
unset _hybrid_vs_shim _hybrid_vs_rest
export ROS_MASTER_URI="${ROS_MASTER_URI:-http://localhost:11311}"
export PYTHONUNBUFFERED=1
unset _hybrid_vs_root
