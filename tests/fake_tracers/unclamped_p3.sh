#!/usr/bin/env bash
# A correct tracer that forgot the clamp and writes P3: every channel the real tracer clamps
# to 255 is written as 529 (maxval 255), everything else as the real tracer has it.
set -e
real="${REAL_RAYTRACER:-$(dirname "$0")/../../Raytracer}"
"$real" -q -o .clamped.ppm "$@"
python3 - <<'PY'
data = open(".clamped.ppm", "rb").read()
start = data.index(b"\n255\n") + 5  # ./Raytracer writes "P6\nW H\n255\n", then the bytes
width, height = data[3:start - 5].split()
values = [529 if v == 255 else v for v in data[start:]]
with open("output.ppm", "w") as f:
    f.write(f"P3\n{int(width)} {int(height)}\n255\n")
    f.write("\n".join(" ".join(map(str, values[i:i + 3])) for i in range(0, len(values), 3)) + "\n")
PY
rm .clamped.ppm
