#!/usr/bin/env bash
# Set everything up and run the whole test suite: unit tests and the integration tests
# that run real processes over real Cyclone DDS.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh --tests
cd build
ctest --output-on-failure --timeout 900 "$@"
