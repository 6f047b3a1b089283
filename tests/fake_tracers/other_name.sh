#!/usr/bin/env bash
# A correct tracer that writes its image as output0.ppm instead of output.ppm.
set -e
real="${REAL_RAYTRACER:-$(dirname "$0")/../../Raytracer}"
"$real" "$@"
mv output.ppm output0.ppm
