#!/usr/bin/env bash
# `make demo`: render the bundled demo scene with both engines and show how they compare.
set -euo pipefail
cd "$(dirname "$0")/.."
scene=scenes/demo.txt
out=out/demo
mkdir -p "$out"
echo "== native tracer"
./Raytracer -o "$out/native.ppm" "$scene"
echo "== ceng2mi (Mitsuba 3, llvm_ad_rgb)"
.venv/bin/ceng2mi render "$scene" -o "$out/ceng2mi.ppm" --png "$out/ceng2mi.png" --exr "$out/ceng2mi.exr"
echo "== comparison"
# compare renders the scene with ceng2mi and runs ./Raytracer as the assignment does.
.venv/bin/ceng2mi compare "$scene" --report "$out/report"
echo "images and report: $out/ (report/: side by side, difference heat map, mask, JSON)"
