#!/usr/bin/env bash
# `ceng2mi grade --slurm` sends its workers to Slurm as sbatch jobs; its tests start a real
# one-node Slurm (munged, slurmctld, slurmd) on this machine. Install Debian's packages with apt
# where we can, else say what to install (the Slurm tests then skip, saying why).
set -euo pipefail
missing=()
for tool in sbatch slurmctld slurmd munged; do
  command -v "$tool" >/dev/null 2>&1 || missing+=("$tool")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "slurm: ok ($(slurmd -V), $(munged --version 2>&1 | awk "{print \$1}"))"
  exit 0
fi
if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
  echo "slurm: ${missing[*]} not found; installing slurm-wlm and munge with apt-get"
  "$(dirname "$0")/apt-install.sh" --no-install-recommends slurm-wlm munge
  # Debian starts the daemons with their own configuration; the tests start their own.
  for unit in slurmctld slurmd munge; do
    systemctl disable --now "$unit" >/dev/null 2>&1 || true
  done
  exit 0
fi
echo "slurm: ${missing[*]} not found. Install them (Debian/Ubuntu: apt-get install slurm-wlm munge);" >&2
echo "       the Slurm tests skip without them." >&2
exit 0
