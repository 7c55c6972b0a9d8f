#!/usr/bin/env bash
# ctest's image_build, the fixture of the image tests: deploy/build-image.sh TAG, once per ctest
# run (with vfs storage even a build whose every layer is cached took 10 minutes on this
# project's loaded 2-core machine). Exits 77 (skipped) without root or podman.
set -euo pipefail
if [ "$(id -u)" -ne 0 ] || ! command -v podman >/dev/null; then
  echo "SKIPPED: needs root and podman (scripts/install-deps.sh installs podman)"
  exit 77
fi
exec bash "$(dirname "$0")/../../deploy/build-image.sh" "$1"
