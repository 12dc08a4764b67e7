#!/usr/bin/env bash
# The main job: set everything up, run the default scenario as separate processes over
# localhost-only DDS, write results/default/ and print its summary.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
out="${1:-results/default}"
rm -rf "$out"
build/bin/ffsr run configs/default.json --out "$out"
