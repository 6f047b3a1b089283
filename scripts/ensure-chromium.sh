#!/usr/bin/env bash
# The gradebook tests open the pages in Debian's headless Chromium (driven by Playwright's
# Python package, which is told to use /usr/bin/chromium and never downloads a browser).
set -euo pipefail
if [ -x /usr/bin/chromium ]; then
  echo "chromium: ok ($(/usr/bin/chromium --version 2>/dev/null || echo /usr/bin/chromium))"
  exit 0
fi
if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
  echo "chromium: not found; installing it with apt-get"
  "$(dirname "$0")/apt-install.sh" chromium
  exit 0
fi
echo "chromium: /usr/bin/chromium not found (Debian/Ubuntu: apt-get install chromium);" >&2
echo "          the gradebook's browser tests are skipped without it." >&2
exit 0
