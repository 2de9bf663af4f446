#!/usr/bin/env bash
# A virtual CAN FD interface for epg monitor on a Linux host (root): vcan0 by default, or the name given.
#   sudo docker/vcan-setup.sh [NAME]
# A real interface (can0) is configured with its bitrates instead, e.g.
#   ip link set can0 type can bitrate 500000 dbitrate 2000000 fd on && ip link set can0 up
set -euo pipefail
name=${1:-vcan0}
modprobe vcan
if ! ip link show "$name" >/dev/null 2>&1; then
    ip link add dev "$name" type vcan
fi
ip link set "$name" mtu 72  # CANFD_MTU: CAN FD frames of 64 data bytes
ip link set "$name" up
ip -details link show "$name"
