#!/usr/bin/env bash
# Installs the Debian 12 packages pina_ceres needs, only those that are missing.
#   scripts/install_deps.sh               # the build's and the tests' packages
#   scripts/install_deps.sh PACKAGE...    # these instead (scripts/render_glb.sh's viewer)
set -euo pipefail
packages=(build-essential cmake pkg-config libeigen3-dev libceres-dev libgoogle-glog-dev
          libgflags-dev libpcl-dev libflann-dev libopencv-dev zlib1g-dev libgtest-dev
          libgmock-dev libbenchmark-dev libtinygltf-dev)
[ $# -eq 0 ] || packages=("$@")
missing=()
for package in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q 'install ok installed'; then
    missing+=("$package")
  fi
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install_deps: all ${#packages[@]} packages present"
  exit 0
fi
echo "install_deps: installing ${missing[*]}"
sudo_cmd=()
[ "$(id -u)" -eq 0 ] || sudo_cmd=(sudo)
"${sudo_cmd[@]}" apt-get update -q
DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" apt-get install -y -q --no-install-recommends \
  "${missing[@]}"
