#!/usr/bin/env bash
# Installs what is missing, builds, and runs trajpred's main job.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake --preset release >/dev/null
cmake --build --preset release
exec ./build/release/train/trajpred predict "$@"
