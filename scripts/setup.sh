#!/usr/bin/env bash
# Installs the Debian 12 packages ffsr-cosim needs (as root) and builds it into build/.
#
#   bash scripts/setup.sh            # what a run needs: scripts/packages-run.txt
#   bash scripts/setup.sh --tests    # and what the tests add: scripts/packages-test.txt
#
# Packages are installed with --no-install-recommends, so that a machine without recommends
# behaves like this one; then scripts/check_tools.sh checks every executable of
# scripts/tools.txt. Idempotent: packages already present are not reinstalled, the build is
# incremental. Each step is announced ("setup: step ..."); a failure names its step.
set -Eeuo pipefail
cd "$(dirname "$0")/.."
tests=0
case "${1:-}" in --tests) tests=1 ;; '') ;; *) echo "usage: $0 [--tests]" >&2; exit 2 ;; esac

current_step=""
step() { current_step="$*"; echo "setup: step: $*"; }
trap 'echo "setup: FAILED at step: $current_step" >&2' ERR

lists=(scripts/packages-run.txt)
[ "$tests" = 0 ] || lists+=(scripts/packages-test.txt)
mapfile -t PACKAGES < <(sed -e 's/#.*//' "${lists[@]}" | awk 'NF {print $1}')
# A node that already brings npm (NodeSource's nodejs does) is kept: Debian's npm would
# conflict with it.
if command -v node >/dev/null && command -v npm >/dev/null; then
  mapfile -t PACKAGES < <(printf '%s\n' "${PACKAGES[@]}" | grep -vxE 'nodejs|npm')
fi

step "packages ($(IFS=' '; echo "${lists[*]}"))"
missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  apt_log="$(mktemp "${TMPDIR:-/tmp}/ffsr-setup-apt.XXXXXX")"
  if ! { $SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"; } > "$apt_log" 2>&1; then
    tail -n 30 "$apt_log" >&2
    echo "setup: apt-get could not install: ${missing[*]} (full output: $apt_log)" >&2
    false
  fi
  rm -f "$apt_log"
fi

step "tools (scripts/tools.txt)"
bash scripts/check_tools.sh "$([ "$tests" = 1 ] && echo test || echo run)"

if [ "$tests" = 1 ]; then
  # The reference MCAP reader (@mcap/core, npm) that tests/integration/test_mcap.py checks
  # run.mcap with, the zstd decompressor Foxglove gives it for the chunks, and Foxglove's own
  # decoders of the CDR state channel (its omgidl schema: @foxglove/omgidl-parser, and
  # @foxglove/omgidl-serialization's MessageReader). Nothing else needs them: a failure here only
  # fails that test, loudly.
  MCAP_JS=.tools/mcap/node_modules
  if [ ! -d "$MCAP_JS/@mcap/core" ] || [ ! -d "$MCAP_JS/@foxglove/wasm-zstd" ] ||
     [ ! -d "$MCAP_JS/@foxglove/omgidl-parser" ] || [ ! -d "$MCAP_JS/@foxglove/omgidl-serialization" ]; then
    step "@mcap/core, @foxglove/wasm-zstd and the omgidl decoders from npm (for test_mcap)"
    mkdir -p .tools/mcap
    (cd .tools/mcap && timeout 300 npm install --no-audit --no-fund --loglevel=error @mcap/core@2.2.2 \
      @foxglove/wasm-zstd@1.0.1 @foxglove/omgidl-parser@1.1.0 @foxglove/omgidl-serialization@1.0.3 >/dev/null) ||
      echo "setup: warning: could not install @mcap/core, @foxglove/wasm-zstd or the omgidl decoders from npm; test_mcap will fail"
  fi
  # The reference Foxglove WebSocket client (@foxglove/ws-protocol's FoxgloveClient) and the
  # `ws` package it runs over in node, which tests/integration/test_bridge.py reads ffsr-bridge with.
  FOXGLOVE_JS=.tools/foxglove/node_modules
  if [ ! -d "$FOXGLOVE_JS/@foxglove/ws-protocol" ] || [ ! -d "$FOXGLOVE_JS/ws" ]; then
    step "@foxglove/ws-protocol and ws from npm (for test_bridge)"
    mkdir -p .tools/foxglove
    (cd .tools/foxglove && timeout 300 npm install --no-audit --no-fund --loglevel=error @foxglove/ws-protocol@0.8.0 \
      ws@8.18.3 >/dev/null) ||
      echo "setup: warning: could not install @foxglove/ws-protocol or ws from npm; test_bridge will fail"
  fi
fi

step "configure (cmake, build/, tests $([ "$tests" = 1 ] && echo on || echo off))"
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DFFSR_BUILD_TESTS="$([ "$tests" = 1 ] && echo ON || echo OFF)" >/dev/null
step "build (cmake --build build)"
cmake --build build -j"$(nproc)"
