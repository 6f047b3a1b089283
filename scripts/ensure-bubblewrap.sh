#!/usr/bin/env bash
# `ceng2mi grade` builds and runs every submission inside bubblewrap (bwrap); the grade tests
# run hostile submissions in it. Install it with apt where we can, else say what to install.
set -euo pipefail
if command -v bwrap >/dev/null 2>&1; then
  echo "bubblewrap: ok ($(bwrap --version))"
  exit 0
fi
if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
  echo "bubblewrap: not found; installing it with apt-get"
  "$(dirname "$0")/apt-install.sh" bubblewrap
  exit 0
fi
echo "bubblewrap: bwrap not found. Install it (Debian/Ubuntu: apt-get install bubblewrap);" >&2
echo "            without it ceng2mi grade refuses to run untrusted code (--no-sandbox to override)." >&2
exit 0
