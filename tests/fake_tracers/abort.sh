#!/usr/bin/env bash
# Dies of SIGABRT, as a failed assert() does.
echo "Raytracer: scene.cpp:42: main: Assertion \`mesh.faces.size() > 0' failed." >&2
kill -ABRT $$
