#!/usr/bin/env bash
# apt-install.sh PACKAGE...: install Debian packages for the set-up scripts (root only).
# Waits up to 10 minutes for the dpkg lock: two set-up steps (or a parallel `make`) may install
# at the same time, and apt-get otherwise fails at once on the lock.
set -euo pipefail
lock=(-o DPkg::Lock::Timeout=600)
apt-get "${lock[@]}" update -qq
DEBIAN_FRONTEND=noninteractive apt-get "${lock[@]}" install -y -qq "$@" >/dev/null
