#!/usr/bin/env bash
# Gradescope runs this once, as root, when it builds the autograder's image (Ubuntu 22.04 or
# 24.04; written by `ceng2mi autograder`). It installs what is missing of: what the students'
# Makefiles use (g++, make), what isolates their code (bubblewrap; setpriv and prlimit from
# util-linux), a Python >= 3.11 with venv, and a libLLVM >= 17 (ceng2mi's renders in the
# diagnosis of a failure); then a venv with ceng2mi's pinned dependencies (requirements.txt;
# ceng2mi itself is python/ beside this script).
set -euo pipefail
root="${CENG2MI_AUTOGRADER_ROOT:-/autograder}"
missing=()
command -v g++ >/dev/null || missing+=(build-essential)
command -v make >/dev/null || missing+=(make)
command -v bwrap >/dev/null || missing+=(bubblewrap)
{ command -v setpriv && command -v prlimit; } >/dev/null || missing+=(util-linux)
if python3 -c 'import sys; sys.exit(sys.version_info < (3, 11))' 2>/dev/null; then
  py=python3
  python3 -c 'import ensurepip' 2>/dev/null || missing+=(python3-venv)
else  # Ubuntu 22.04's python3 is 3.10; the pinned numpy needs 3.11
  py=python3.11
  python3.11 -c 'import ensurepip' 2>/dev/null || missing+=(python3.11 python3.11-venv)
fi
newest=0  # Dr.Jit's LLVM backend aborts on LLVM 14/15
for f in /usr/lib/x86_64-linux-gnu/libLLVM*.so* /usr/lib/libLLVM*.so*; do
  [ -e "$f" ] || continue
  v=$(basename "$f" | sed -E 's/^libLLVM-?([0-9]+).*/\1/')
  case "$v" in ''|*[!0-9]*) continue;; esac
  [ "$v" -gt "$newest" ] && newest=$v
done
if [ ${#missing[@]} -gt 0 ] || [ "$newest" -lt 17 ]; then
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  [ ${#missing[@]} -eq 0 ] || apt-get install -y -qq "${missing[@]}" >/dev/null
  if [ "$newest" -lt 17 ]; then
    # Ubuntu 24.04 has 17-19, 22.04 none: there the verdicts still hold (numpy only) and the
    # diagnosis says it is unavailable.
    for v in 19 18 17; do apt-get install -y -qq "libllvm$v" >/dev/null 2>&1 && break; done
  fi
fi
"$py" -m venv "$root/venv"
"$root/venv/bin/python" -m pip install -q -r "$root/source/requirements.txt"
# The native reference, which the diagnosis of a failure compares with, and the build with its
# mistake switches (a variant a diagnosis needs is then a hard link to it, native/README.md).
if [ -f "$root/source/Makefile" ]; then
  make -s -C "$root/source" Raytracer build/mistakes/switches/Raytracer
fi
# Fail the image build here, not every submission later, if the install did not work.
PYTHONPATH="$root/source/python" "$root/venv/bin/python" -c 'import ceng2mi.gradescope.grader'
echo "ceng2mi autograder: set up in $root (python: $py, libLLVM: $newest${missing[*]:+, installed: ${missing[*]}})"
