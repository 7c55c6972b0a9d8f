#!/usr/bin/env bash
# Installs what is missing, builds, and runs the tests: `scripts/test.sh [release|asan|tsan]`.
# release (default): every test; asan: the tests labelled asan under ASan+UBSan; tsan: the
# concurrent core under TSan (its build preset builds only those test binaries).
set -euo pipefail
cd "$(dirname "$0")/.."
preset=${1:-release}
bash scripts/install-deps.sh
cmake --preset "$preset" >/dev/null
cmake --build --preset "$preset"
ctest --preset "$preset" --timeout 900 -j "$(nproc)" --no-tests=error
