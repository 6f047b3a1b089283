#!/usr/bin/env bash
# Dr.Jit's LLVM backend loads the newest /usr/lib/x86_64-linux-gnu/libLLVM*.so*.
# LLVM 14/15 (Debian 12's default) abort on the first kernel ("Cannot select ... fminimum"),
# so make sure a libLLVM >= 17 is present, installing libllvm19 with apt where we can.
set -euo pipefail
newest=0
for f in /usr/lib/x86_64-linux-gnu/libLLVM*.so* /usr/lib/libLLVM*.so* /usr/lib64/libLLVM*.so*; do
  [ -e "$f" ] || continue
  v=$(basename "$f" | sed -E 's/^libLLVM-?([0-9]+).*/\1/')
  case "$v" in ''|*[!0-9]*) continue;; esac
  [ "$v" -gt "$newest" ] && newest=$v
done
if [ -n "${DRJIT_LIBLLVM_PATH:-}" ] || [ "$newest" -ge 17 ]; then
  echo "libLLVM: ok (newest found: ${newest}${DRJIT_LIBLLVM_PATH:+, DRJIT_LIBLLVM_PATH=$DRJIT_LIBLLVM_PATH})"
  exit 0
fi
if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
  echo "libLLVM: newest is ${newest:-none} (< 17); installing libllvm19 with apt-get"
  "$(dirname "$0")/apt-install.sh" libllvm19
  exit 0
fi
echo "libLLVM: no libLLVM >= 17 found. Install LLVM 17 or newer (Debian/Ubuntu: apt-get install libllvm19)" >&2
echo "         or set DRJIT_LIBLLVM_PATH=/path/to/libLLVM.so. ceng2mi --variant scalar_rgb works without it." >&2
exit 0
