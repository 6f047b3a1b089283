#!/usr/bin/env bash
# apt-install.sh PACKAGE...: install Debian packages for the set-up scripts (root only).
# The set-up steps run side by side under `make -j`, and `apt-get update` fails at once on the
# lists lock (DPkg::Lock::Timeout covers only dpkg's), so our own installs take turns on a
# lock file; the timeout still waits for anyone else's apt.
set -euo pipefail
exec 9>/var/lock/ceng2mi-apt-install.lock
flock -w 900 9
lock=(-o DPkg::Lock::Timeout=600)
apt-get "${lock[@]}" update -qq
DEBIAN_FRONTEND=noninteractive apt-get "${lock[@]}" install -y -qq "$@" >/dev/null
