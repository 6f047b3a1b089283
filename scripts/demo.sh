#!/usr/bin/env bash
# Render a bundled scene with the native tracer (and ceng2mi once it exists) and compare.
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p out/demo
./Raytracer -o out/demo/native.ppm scenes/demo.txt
echo "native image: out/demo/native.ppm"
