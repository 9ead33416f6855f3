#!/usr/bin/env bash
# Installs every Debian 12 package the product needs to build, test and run.
# Idempotent and non-interactive: installs only what is missing, safe to rerun.
set -euo pipefail

PACKAGES=(
  build-essential cmake pkg-config git ca-certificates
  libboost-dev libboost-program-options-dev
  libzstd-dev libglfw3-dev libglm-dev libopenexr-dev libimath-dev
  protobuf-compiler libprotobuf-dev
  libembree-dev libtbb-dev libassimp-dev assimp-testmodels
  libgtest-dev libgmock-dev libbenchmark-dev
  libssl-dev libpng-dev libstb-dev
  nlohmann-json3-dev libtomlplusplus-dev
  libhealpix-cxx-dev libs2-dev
  xvfb xauth libgl1-mesa-dri libglx-mesa0 libegl-mesa0 libegl-dev libgles-dev libepoxy-dev
  python3 python3-matplotlib
  iperf3 iproute2
  libjpeg62-turbo-dev libwebp-dev libaom-dev libjxl-dev
  clang libclang-rt-14-dev
  file systemd
  slurm-wlm munge
  haproxy
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#PACKAGES[@]} packages present"
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
echo "install-deps: installing ${#missing[@]} missing packages: ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
echo "install-deps: done"
