#!/usr/bin/env bash
# Writes a correct output.ppm, then reports failure with exit status 3.
real="${REAL_RAYTRACER:-$(dirname "$0")/../../Raytracer}"
"$real" "$@"
echo "warning: something went wrong at exit" >&2
exit 3
