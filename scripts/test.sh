#!/usr/bin/env bash
# Builds and runs the test suite.
#   scripts/test.sh              release build, every test (unit, physics, e2e; a private Slurm
#                                cluster is started for the Slurm tests and stopped at the end)
#   scripts/test.sh --sanitize   ASan+UBSan build, the unit tests
#   scripts/test.sh --tsan       ThreadSanitizer build, the unit tests that exercise threads
#                                (the HTTP server, the store, the pool, the API: GS_TSAN_TESTS)
# It first installs what the tests need beyond the build's packages (scripts/setup.sh --test), so
# that `scripts/setup.sh && scripts/test.sh` works on a bare machine.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh --test
preset=release
if [[ "${1:-}" == "--sanitize" ]]; then preset=asan; fi
if [[ "${1:-}" == "--tsan" ]]; then preset=tsan; fi
jobs=$(nproc 2>/dev/null || echo 2)
# The release run includes the tests against a real Slurm cluster: start a private one (from
# ../shared/slurm, beside this repository) unless SLURM_CONF already names one.
if [[ "$preset" == release && -z "${SLURM_CONF:-}" ]]; then
  slurm_dir="$(cd .. && pwd)/shared/slurm"
  if [[ -f "$slurm_dir/start-slurm.sh" ]]; then
    eval "$(bash "$slurm_dir/start-slurm.sh")"
    trap 'bash "$slurm_dir/stop-slurm.sh" --purge >/dev/null 2>&1 || true' EXIT
  else
    echo "test.sh: no $slurm_dir/start-slurm.sh: the Slurm tests will fail" >&2
  fi
fi
cmake --preset "$preset"
cmake --build --preset "$preset" -j "$jobs"
# The Python client (python/) for Debian's python3, beside its python3-pandas and python3-h5py
# (the first python3/pip3 on PATH may be another interpreter's). Built from a copy, offline
# with the installed setuptools; --break-system-packages: Debian's pip refuses a system install
# without it, and --no-deps leaves the system's packages as they are. The tests do not use
# this copy: they import python/ of this tree.
if [[ "$preset" == release ]]; then
  py_src=$(mktemp -d)
  cp -r python/. "$py_src"
  rm -rf "$py_src/build" "$py_src"/*.egg-info
  /usr/bin/python3 -m pip install --quiet --no-deps --no-build-isolation --no-index \
    --break-system-packages --root-user-action=ignore --disable-pip-version-check "$py_src"
  rm -rf "$py_src"
fi
# --no-tests=error: a build configured without GoogleTest has no tests, which is a failure here.
ctest --preset "$preset" -j "$jobs" --no-tests=error
