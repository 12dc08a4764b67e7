#!/usr/bin/env bash
# Installs the Debian 12 packages ffsr-cosim needs (as root) and builds it into build/.
# Idempotent: packages already present are not reinstalled; the build is incremental.
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGES=(cmake ninja-build g++ cyclonedds-dev cyclonedds-tools libsimbody-dev libeigen3-dev
          nlohmann-json3-dev libspdlog-dev libgtest-dev libgmock-dev python3 python3-numpy
          python3-matplotlib iproute2 procps libfastrtps-dev fastddsgen)
PACKAGES+=(podman podman-compose runc netavark aardvark-dns debootstrap)  # container and multi-host tests

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
fi

# The reference MCAP reader (@mcap/core, npm) that tests/integration/test_mcap.py checks
# run.mcap with. Nothing else needs it: a failure here only fails that test, loudly.
MCAP_JS=.tools/mcap/node_modules/@mcap/core
if [ ! -d "$MCAP_JS" ]; then
  if ! command -v npm >/dev/null; then
    SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq nodejs npm >/dev/null || true
  fi
  mkdir -p .tools/mcap
  (cd .tools/mcap && timeout 300 npm install --no-audit --no-fund --loglevel=error @mcap/core@2.2.2 >/dev/null) ||
    echo "setup: warning: could not install @mcap/core from npm; test_mcap will fail"
fi

cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j"$(nproc)"
