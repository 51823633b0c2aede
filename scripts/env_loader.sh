#!/usr/bin/env bash
# roslaunch <machine> env-loader: sets up this package's environment on the host, then runs the node.
source "$(dirname "$0")/../env.sh" || exit 1
exec "$@"
