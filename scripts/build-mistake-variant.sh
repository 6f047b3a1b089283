#!/usr/bin/env bash
# build-mistake-variant.sh IDS: builds build/mistakes/Raytracer-IDS, the tracer with the mistake
# switches IDS (catalogue ids joined by '+', sorted) turned on; `make build/mistakes/Raytracer-IDS`
# runs it (native/README.md, "Mistake switches").
#
# A translation unit is compiled with only the switches its code mentions (the .cpp and the
# headers it includes); every other unit is the object of the correct build. Objects are kept
# in build/mistakes/obj/, one per (compiler flags, unit, switches), so a variant usually costs one
# unit's compile and a link.
set -euo pipefail
cd "$(dirname "$0")/.."
CXX=${CXX:-g++}
CXXFLAGS=${CXXFLAGS:--std=c++17 -O3 -march=x86-64-v2 -ffp-contract=off -Wall -Wextra -pthread}
LDFLAGS=${LDFLAGS:--pthread}

ids=${1:?usage: build-mistake-variant.sh ID[+ID...]}
out=build/mistakes/Raytracer-$ids
fail() { echo "build-mistake-variant: $out: $*" >&2; exit 2; }

known=$(grep -ohE 'MISTAKE_[A-Z0-9_]+' native/*.cpp native/*.h | sort -u)
IFS=+ read -r -a list <<<"$ids"
canonical=$(printf '%s\n' "${list[@]}" | LC_ALL=C sort -u | paste -sd+)
[ "$canonical" = "$ids" ] || fail "ids must be sorted and distinct: Raytracer-$canonical"
macros=()
for id in "${list[@]}"; do
  [[ $id =~ ^[a-z0-9]+(-[a-z0-9]+)*$ ]] || fail "'$id' is not a mistake id"
  macro=MISTAKE_$(tr 'a-z-' 'A-Z_' <<<"$id")
  grep -qx "$macro" <<<"$known" || fail "unknown mistake '$id' (no $macro in native/)"
  macros+=("$macro")
done

objdir=build/mistakes/obj/$(printf '%s' "$CXX $CXXFLAGS" | md5sum | cut -c1-8)
mkdir -p "$objdir"
objects=()
for src in native/*.cpp; do
  unit=$(basename "$src" .cpp)
  deps=$("$CXX" -MM "$src" | sed 's/^[^:]*://; s/\\//g')
  flags=() used=()
  for i in "${!macros[@]}"; do
    # shellcheck disable=SC2086  # deps is a list of paths
    if grep -qw "${macros[$i]}" $deps; then flags+=("-D${macros[$i]}"); used+=("${list[$i]}"); fi
  done
  key=$(IFS=+; echo "${used[*]:-none}")
  obj=$objdir/$unit.$key.o
  stale=0
  for dep in $deps; do
    if [ "$dep" -nt "$obj" ]; then stale=1; fi  # (also when there is no object yet)
  done
  if [ "$stale" = 1 ]; then
    # shellcheck disable=SC2086  # CXXFLAGS is a list of flags
    "$CXX" $CXXFLAGS "${flags[@]}" -c "$src" -o "$obj.$$.tmp"
    mv "$obj.$$.tmp" "$obj"  # whole objects only, also when two builds share one
  fi
  objects+=("$obj")
done
# shellcheck disable=SC2086
"$CXX" $CXXFLAGS -o "$out.$$.tmp" "${objects[@]}" $LDFLAGS
mv "$out.$$.tmp" "$out"
