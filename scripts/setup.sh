#!/usr/bin/env bash
# Installs grainsweep's Debian 12 build and test dependencies, only those that are missing.
# Idempotent: a second run installs nothing.
set -euo pipefail

packages=(
  build-essential cmake ninja-build pkg-config git
  libssl-dev zlib1g-dev libsqlite3-dev sqlite3 libeigen3-dev libhdf5-dev hdf5-tools nlohmann-json3-dev
  libcpp-httplib-dev libmicrohttpd-dev libcli11-dev libgtest-dev libgmock-dev libbenchmark-dev
  python3-h5py python3-jsonschema python3-numpy python3-matplotlib python3-pandas python3-pip curl chromium clang-14 clang-tidy-14 clang-format-14 libfuzzer-14-dev
  slurmctld slurmd slurm-client munge
)
if [[ "${GS_WITH_LAMMPS:-0}" == 1 ]]; then packages+=(lammps); fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
as_root=()
if [[ $(id -u) -ne 0 ]]; then as_root=(sudo); fi
export DEBIAN_FRONTEND=noninteractive
apt_install() {
  # With recommends, as the machines the suite was validated on (Chromium runs headless with them).
  if ! "${as_root[@]}" apt-get install -y "$@"; then
    "${as_root[@]}" apt-get update
    "${as_root[@]}" apt-get install -y "$@"
  fi
}

if ((${#missing[@]} == 0)); then
  echo "setup: all ${#packages[@]} packages present"
else
  echo "setup: installing ${missing[*]}"
  apt_install "${missing[@]}"
fi

# The status page's charting library (embedded in the binary at build time) and the browser
# tests' driver, from npm as pinned by web/package-lock.json; installed again only when the lock
# file changed. Node.js and npm come from Debian unless the machine has them already.
if ! command -v npm >/dev/null 2>&1; then
  echo "setup: installing nodejs npm"
  apt_install nodejs npm
fi
web="$(cd "$(dirname "$0")/../web" && pwd)"
stamp="$web/node_modules/.grainsweep-package-lock.json"
if cmp -s "$web/package-lock.json" "$stamp"; then
  echo "setup: web/node_modules up to date"
else
  echo "setup: npm ci in web/"
  (cd "$web" && npm ci --no-audit --no-fund)
  cp "$web/package-lock.json" "$stamp"
fi
