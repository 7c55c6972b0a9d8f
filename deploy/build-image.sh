#!/usr/bin/env bash
# Builds the trajpred-server container image from this checkout with podman:
#   deploy/build-image.sh [TAG]        (default trajpred-server:latest)
# Where debian:bookworm-slim is not in local storage (no registry reachable), it is first made
# from Debian's mirror with debootstrap and `podman import`, so deploy/Dockerfile stays the
# conventional one `docker build -f deploy/Dockerfile .` also takes.
#
# PODMAN_OPTS (default "--storage-driver vfs --runtime runc") are podman's global options: vfs
# and runc work as root on hosts whose cgroup layout or kernel the defaults (overlay, crun) do
# not; set PODMAN_OPTS="" where the defaults work. Needs root for debootstrap.
set -euo pipefail
cd "$(dirname "$0")/.."
tag=${1:-trajpred-server:latest}
read -r -a podman_opts <<<"${PODMAN_OPTS---storage-driver vfs --runtime runc}"
podman=(podman "${podman_opts[@]}")
# Explicit limits: podman's defaults (the host's) are refused by some runtimes.
limits=(--ulimit nofile=1024:1024 --ulimit nproc=1024:1024)
mirror=${DEBIAN_MIRROR:-http://deb.debian.org/debian}

if ! "${podman[@]}" image exists debian:bookworm-slim; then
  echo "build-image: creating debian:bookworm-slim with debootstrap from $mirror"
  rootfs=$(mktemp -d)
  chmod 755 "$rootfs"  # the image's /: mktemp makes it private
  trap 'rm -rf "$rootfs"' EXIT
  debootstrap --variant=minbase bookworm "$rootfs" "$mirror" >"$rootfs.log" 2>&1 ||
    { cat "$rootfs.log" >&2; exit 1; }
  rm -f "$rootfs.log"
  # What Debian's own slim image leaves out: package caches and lists, documentation, locales.
  rm -rf "$rootfs"/var/cache/apt/archives/*.deb "$rootfs"/var/cache/apt/*.bin \
    "$rootfs"/var/lib/apt/lists/* "$rootfs"/usr/share/doc/* "$rootfs"/usr/share/man/* \
    "$rootfs"/usr/share/info/* "$rootfs"/usr/share/locale/*
  tar -C "$rootfs" -c . | "${podman[@]}" import \
    --change 'ENV PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin' \
    --change 'CMD ["bash"]' - debian:bookworm-slim >/dev/null
fi

commit=$(git rev-parse HEAD 2>/dev/null || echo unknown)
git diff --quiet HEAD 2>/dev/null || commit="$commit-dirty"
"${podman[@]}" build --network host "${limits[@]}" --build-arg TRAJPRED_GIT_COMMIT="$commit" \
  -f deploy/Dockerfile -t "$tag" .
size=$("${podman[@]}" image inspect --format '{{.Size}}' "$tag")
echo "build-image: $tag built ($((size / 1000000)) MB)"
