#!/usr/bin/env bash
# build-mistake-variant.sh IDS: makes build/mistakes/Raytracer-IDS, the tracer with the mistake
# switches IDS (catalogue ids joined by '+', sorted) turned on; `make build/mistakes/Raytracer-IDS`
# runs it (native/README.md, "Mistake switches").
#
# A variant is a hard link to build/mistakes/switches/Raytracer (or, with float-precision, to its
# float build): that tracer reads its switches from the name it is run under, and refuses a name
# it cannot be (an unknown id, ids out of order, two that exclude each other). Nothing is compiled.
set -euo pipefail
cd "$(dirname "$0")/.."
ids=${1:?usage: build-mistake-variant.sh ID[+ID...]}
name=Raytracer-$ids
build=build/mistakes/switches/Raytracer
if [[ +$ids+ == *+float-precision+* ]]; then build=build/mistakes/switches/Raytracer-float-precision; fi

# Linked under its own name in a folder of its own, asked whether that name is one it can be,
# then moved into place: a refused name leaves nothing behind.
staging=$(mktemp -d build/mistakes/.staging.XXXXXX)
trap 'rm -rf "$staging"' EXIT
ln "$build" "$staging/$name"
if ! refused=$("$staging/$name" --help 2>&1 >/dev/null); then
  echo "build-mistake-variant: build/mistakes/$name: ${refused#Raytracer: }" >&2
  exit 2
fi
# (already there when only the build it is not linked to was remade: rename() would do nothing)
if ! [ "$staging/$name" -ef "build/mistakes/$name" ]; then mv -f "$staging/$name" "build/mistakes/$name"; fi
