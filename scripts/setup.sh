#!/usr/bin/env bash
# Installs grainsweep's Debian 12 build and test dependencies, only those that are missing.
# Idempotent: a second run installs nothing.
set -euo pipefail

packages=(
  build-essential cmake ninja-build pkg-config git
  libsqlite3-dev sqlite3 libeigen3-dev libhdf5-dev hdf5-tools nlohmann-json3-dev
  libcpp-httplib-dev libmicrohttpd-dev libcli11-dev libgtest-dev libgmock-dev libbenchmark-dev
  python3-h5py python3-numpy python3-matplotlib python3-pandas curl chromium clang-14 libfuzzer-14-dev
  slurmctld slurmd slurm-client munge
)
if [[ "${GS_WITH_LAMMPS:-0}" == 1 ]]; then packages+=(lammps); fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]} == 0)); then
  echo "setup: all ${#packages[@]} packages present"
  exit 0
fi

echo "setup: installing ${missing[*]}"
as_root=()
if [[ $(id -u) -ne 0 ]]; then as_root=(sudo); fi
export DEBIAN_FRONTEND=noninteractive
# With recommends, as the machines the suite was validated on (Chromium runs headless with them).
if ! "${as_root[@]}" apt-get install -y "${missing[@]}"; then
  "${as_root[@]}" apt-get update
  "${as_root[@]}" apt-get install -y "${missing[@]}"
fi
