#!/usr/bin/env bash
# Installs the Debian 12 packages grainsweep needs, only those that are missing, and the status
# page's charting library (web/node_modules).
#   scripts/setup.sh          what building and running the grainsweep binary need
#   scripts/setup.sh --test   that, and what the test suite, the fuzz targets and clang-tidy need
#                             (scripts/test.sh runs this first)
#   scripts/setup.sh --list [--test]   prints those Debian packages, one a line, and installs nothing
# Idempotent: a second run installs nothing and says so.
set -euo pipefail

with_tests=0
list_only=0
for arg in "$@"; do
  case "$arg" in
    --test) with_tests=1 ;;
    --list) list_only=1 ;;
    *) echo "usage: scripts/setup.sh [--list] [--test]" >&2; exit 2 ;;
  esac
done

# What the grainsweep target compiles and links (CMakeLists.txt, scheduler/api/CMakeLists.txt),
# without recommends: none of them needs one to build.
build_packages=(
  build-essential cmake ninja-build pkg-config git ca-certificates
  libssl-dev zlib1g-dev libsqlite3-dev libeigen3-dev libhdf5-dev nlohmann-json3-dev
  libcpp-httplib-dev libmicrohttpd-dev libcli11-dev
)
# What the tests, scripts/fuzz.sh and scripts/tidy.sh use, with recommends, as on the machines
# the suite was validated on (Chromium runs headless with them).
test_packages=(
  libgtest-dev libgmock-dev libbenchmark-dev sqlite3 hdf5-tools
  python3-h5py python3-jsonschema python3-numpy python3-matplotlib python3-pandas python3-pip
  curl chromium clang-14 clang-tidy-14 clang-format-14 libfuzzer-14-dev
  slurmctld slurmd slurm-client munge
)
if [[ "${GS_WITH_LAMMPS:-0}" == 1 ]]; then test_packages+=(lammps); fi
if ((list_only)); then
  printf '%s\n' "${build_packages[@]}"
  if ((with_tests)); then printf '%s\n' "${test_packages[@]}"; fi
  exit 0
fi

as_root=()
if [[ $(id -u) -ne 0 ]]; then as_root=(sudo); fi
export DEBIAN_FRONTEND=noninteractive

missing_of() {
  local p
  for p in "$@"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || echo "$p"
  done
}
# A bare machine may have no package lists yet, or stale ones: update once and try again.
apt_install() {
  if ! "${as_root[@]}" apt-get install -y "$@"; then
    "${as_root[@]}" apt-get update
    "${as_root[@]}" apt-get install -y "$@"
  fi
}
# install WHAT [apt-get options...] -- PACKAGES...
install() {
  local what=$1
  shift
  local options=()
  while [[ "$1" != -- ]]; do options+=("$1"); shift; done
  shift
  local missing
  mapfile -t missing < <(missing_of "$@")
  if ((${#missing[@]} == 0)); then
    echo "setup: all $# $what packages present"
  else
    echo "setup: installing ${missing[*]}"
    apt_install "${options[@]}" "${missing[@]}"
  fi
}

install build --no-install-recommends -- "${build_packages[@]}"
if ((with_tests)); then install test -- "${test_packages[@]}"; fi

# The status page's charting library (embedded in the binary at build time) and, for the tests,
# the browser tests' driver (a dev dependency), from npm as pinned by web/package-lock.json;
# installed again only when the lock file changed or the tests need the driver. Node.js and npm
# come from Debian unless the machine has them already.
if ! command -v npm >/dev/null 2>&1; then
  echo "setup: installing nodejs npm"
  apt_install --no-install-recommends nodejs npm
fi
web="$(cd "$(dirname "$0")/../web" && pwd)"
full_stamp="$web/node_modules/.grainsweep-package-lock.json"
runtime_stamp="$web/node_modules/.grainsweep-package-lock.runtime.json"
if cmp -s "$web/package-lock.json" "$full_stamp" ||
  { ((!with_tests)) && cmp -s "$web/package-lock.json" "$runtime_stamp"; }; then
  echo "setup: web/node_modules up to date"
elif ((with_tests)); then
  echo "setup: npm ci in web/"
  (cd "$web" && npm ci --no-audit --no-fund)
  cp "$web/package-lock.json" "$full_stamp"
else
  echo "setup: npm ci --omit=dev in web/ (the charting library)"
  (cd "$web" && npm ci --omit=dev --no-audit --no-fund)
  cp "$web/package-lock.json" "$runtime_stamp"
fi
