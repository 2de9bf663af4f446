#!/usr/bin/env bash
# CI: build the vcan guest (tests/system/vcan_vm.py: Debian's kernel via apt-get download, a busybox initramfs with
# the CAN, tc and 9p modules) into .cache/vcan-vm, once. .ci/run starts it in the background while the tests run;
# tests/system/test_vcan_guest.py waits for it on the build's lock. About 30 s on an idle 2-core machine (84 s
# measured under load), a 71 MB download; nothing when .cache/vcan-vm already holds this recipe's build.
set -euo pipefail
cd "$(dirname "$0")/.."
exec python3 tests/system/vcan_vm.py build
