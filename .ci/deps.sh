#!/usr/bin/env bash
# Installs the Debian 12 packages axisid needs (only those missing). As root it runs apt-get;
# otherwise it prints the exact apt-get line and fails.
set -euo pipefail
packages=(
  build-essential cmake pkg-config
  libeigen3-dev libnlopt-cxx-dev libsundials-dev libboost-dev
  libgtest-dev libbenchmark-dev libcli11-dev nlohmann-json3-dev libfmt-dev
  libmatio-dev libhdf5-dev zlib1g-dev libdeflate-dev nettle-dev gnuplot-nox
  libceres-dev python3-numpy python3-scipy
  pybind11-dev python3-pybind11 python3-dev python3-pytest python3-matplotlib
  python3-venv python3-pip python3-setuptools python3-wheel
  clang-format
)
# Optional extras for the reliability checks (fuzzing with clang's libFuzzer).
if [ "${AXISID_WITH_FUZZ:-0}" = "1" ]; then
  packages+=(clang libclang-rt-14-dev)
fi
missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi
line="apt-get install -y --no-install-recommends ${missing[*]}"
if [ "$(id -u)" -ne 0 ]; then
  echo "axisid: missing Debian packages. Run as root:" >&2
  echo "  apt-get update && $line" >&2
  exit 1
fi
echo "axisid: installing ${missing[*]}" >&2
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
$line
