#!/usr/bin/env bash
# System phase: build the container image with podman, as a user elsewhere builds it from python:3.11-slim.
# 1. the local base image (no public image registry here): debootstrap's minbase bookworm with python3 and its
#    venv module, imported into podman as $EPG_BASE_IMAGE; made once, then reused by name;
# 2. docker/Dockerfile built on it as $EPG_IMAGE (--format docker: the HEALTHCHECK is kept).
# .ci/run starts this in the background while pytest runs; tests/docker/test_container_image.py waits for the
# status file it leaves in $EPG_PODMAN_STATE ("ok IMAGE" or "failed RC"), the log beside it.
set -euo pipefail
cd "$(dirname "$0")/.."
export CONTAINERS_CONF=$PWD/docker/containers.conf
IMAGE=${EPG_IMAGE:-localhost/epg:ci}
BASE=${EPG_BASE_IMAGE:-localhost/epg-base:bookworm}
STATE=${EPG_PODMAN_STATE:-.ci/out/podman}
MIRROR=${EPG_DEBIAN_MIRROR:-http://deb.debian.org/debian}

mkdir -p "$STATE"
rm -f "$STATE/status"
echo $$ > "$STATE/pid"
exec {out}>&1 >"$STATE/build.log" 2>&1
say() { echo "== podman: $*"; echo "== podman: $*" >&"$out"; }  # the summary lines also to the caller's output
rootfs=
finish() {
    local rc=$?
    [[ -z $rootfs ]] || rm -rf "$rootfs"
    if ((rc == 0)); then echo "ok $IMAGE"; else say "failed ($rc), see $STATE/build.log"; echo "failed $rc"; fi \
        > "$STATE/status.tmp"
    mv "$STATE/status.tmp" "$STATE/status"
}
trap finish EXIT

if podman image exists "$BASE"; then
    say "base image $BASE present"
else
    t0=$SECONDS
    rootfs=$(mktemp -d)
    debootstrap --variant=minbase --include=python3,python3-venv bookworm "$rootfs" "$MIRROR"
    chroot "$rootfs" apt-get clean
    rm -rf "$rootfs"/var/lib/apt/lists/*
    tar -C "$rootfs" -c . | podman import --change 'CMD ["python3"]' - "$BASE"
    say "base image $BASE made in $((SECONDS - t0)) s"
fi

# the build's pip trusts what this host trusts (a TLS-intercepting proxy's CA, if any): its CA bundle, mounted
# into the RUN steps only
ca=(); host_ca=/etc/ssl/certs/ca-certificates.crt
[[ ! -f $host_ca ]] || ca=(--volume "$host_ca:/run/host-ca.crt:ro" --build-arg PIP_CERT=/run/host-ca.crt)
previous=$(podman image inspect --format '{{.Id}}' "$IMAGE" 2>/dev/null || true)
t0=$SECONDS
podman build --format docker --network=host --build-arg "BASE=$BASE" "${ca[@]}" -f docker/Dockerfile -t "$IMAGE" .
say "image $IMAGE built in $((SECONDS - t0)) s, $(podman image inspect --format '{{.Size}}' "$IMAGE") bytes"
# the image this build replaced, untagged now: removed unless a container or a later build still uses it
if [[ -n $previous && $previous != "$(podman image inspect --format '{{.Id}}' "$IMAGE")" ]]; then
    podman rmi "$previous" >/dev/null 2>&1 || true
fi
