#!/usr/bin/env bash
# Gradescope runs this once, as root, when it builds the autograder's image (Ubuntu 22.04 or
# 24.04; written by `ceng2mi autograder`). It installs what the students' Makefiles use (g++,
# make), what isolates their code (bubblewrap; setpriv and prlimit from util-linux), a Python
# >= 3.11 with ceng2mi's pinned dependencies (requirements.txt; ceng2mi itself is python/ in
# this folder), and a libLLVM >= 17 for ceng2mi's renders in the diagnosis of a failure.
set -euo pipefail
root="${CENG2MI_AUTOGRADER_ROOT:-/autograder}"
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq build-essential make bubblewrap util-linux python3 python3-venv >/dev/null
py=python3
if ! python3 -c 'import sys; sys.exit(sys.version_info < (3, 11))'; then
  # Ubuntu 22.04's python3 is 3.10; the pinned numpy needs 3.11.
  apt-get install -y -qq python3.11 python3.11-venv >/dev/null
  py=python3.11
fi
# Dr.Jit's LLVM backend aborts on LLVM 14/15; Ubuntu 24.04 has 17-19. Without one the verdicts
# still hold (they need numpy only) and the diagnosis says it is unavailable.
for v in 19 18 17; do
  apt-get install -y -qq "libllvm$v" >/dev/null 2>&1 && break
done
"$py" -m venv "$root/venv"
"$root/venv/bin/python" -m pip install -q --upgrade pip
"$root/venv/bin/python" -m pip install -q -r "$root/source/requirements.txt"
# Fail the image build here, not every submission later, if the install did not work.
PYTHONPATH="$root/source/python" "$root/venv/bin/python" -c 'import ceng2mi.gradescope.grader'
