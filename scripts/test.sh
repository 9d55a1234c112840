#!/usr/bin/env bash
# Builds and runs the test suite.
#   scripts/test.sh              release build, every test (unit, physics, e2e)
#   scripts/test.sh --sanitize   ASan+UBSan build, the unit tests
#   scripts/test.sh --tsan       ThreadSanitizer build, the unit tests
set -euo pipefail
cd "$(dirname "$0")/.."
preset=release
if [[ "${1:-}" == "--sanitize" ]]; then preset=asan; fi
if [[ "${1:-}" == "--tsan" ]]; then preset=tsan; fi
jobs=$(nproc 2>/dev/null || echo 2)
cmake --preset "$preset"
cmake --build --preset "$preset" -j "$jobs"
ctest --preset "$preset" -j "$jobs"
