#!/usr/bin/env bash
# The map of speed against error (docs/exploration.md, "Which method for which view"): runs the
# five sweeps of traces/sweeps/map/ (a smooth blob, the high-frequency checker, a magnified close
# eye, a fly-through, the MRI head; every method at several base rates, the array at P = 16, the
# Gaussian reference), then host/scripts/plot_map.py for one Pareto plot per scene class
# (docs/img/map/) and the tables (OUT/tables.md).
# Usage: host/scripts/speed_error_map.sh [ERCUBE] [OUT]     (about 40 minutes on 2 cores; resumes)
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
ercube="$(realpath "${1:-$root/build/host/ercube}")"
out="$(realpath -m "${2:-out/map}")"
mkdir -p "$out"
t0=$(date +%s)
for s in blob checker magnified flythrough mri; do
  "$ercube" sweep "$root/traces/sweeps/map/$s.toml" --jobs 2 --out "$out/$s"
  echo "speed_error_map: $s done, $(( $(date +%s) - t0 )) s" >&2
done
/usr/bin/python3 "$root/host/scripts/plot_map.py" "$out" "$root/docs/img/map" >"$out/tables.md"
echo "speed_error_map: wrote $out/tables.md and docs/img/map/*.png in $(( $(date +%s) - t0 )) s" >&2
