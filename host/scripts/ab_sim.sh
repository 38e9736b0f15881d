#!/usr/bin/env bash
# A/B timing of the array: runs `ercube sim` on the checker frame of docs/performance.md (N³
# volume, the eye at (N/2, N/2, -N/4), an N x N image) with each given binary in turn, REPEAT
# rounds, and prints the render's wall seconds (kernel.wall_seconds) and cycles of each run.
# Alternating the binaries in one session is what makes two builds comparable on a shared,
# noisy machine (docs/performance.md, "The array's memory streams").
#
#   host/scripts/ab_sim.sh N PES REPEAT ERCUBE [ERCUBE...]
#   host/scripts/ab_sim.sh 192 16 3 /tmp/ercube-before build/host/ercube
set -euo pipefail
if [ $# -lt 4 ]; then
  echo "usage: ab_sim.sh N PES REPEAT ERCUBE [ERCUBE...]" >&2
  exit 64
fi
N=$1; P=$2; R=$3; shift 3
C=$((N / 2)); E=$((N / 4))
OUT=$(mktemp -d)
trap 'rm -rf "$OUT"' EXIT
for _ in $(seq "$R"); do
  for b in "$@"; do
    "$b" sim -p volume.generator=\"checker\" -p "volume.size=[$N,$N,$N]" -p "camera.eye=[$C,$C,-$E]" \
      -p "camera.look_at=[$C,$C,$C]" -p "camera.image=[$N,$N]" --pes "$P" --out "$OUT/run" > /dev/null
    python3 -c "import json, sys; s = json.load(open(sys.argv[2])); print(sys.argv[1], round(s['values']['kernel.wall_seconds'], 3), 's', s['counters']['kernel.cycles'], 'cycles')" "$b" "$OUT/run/stats.json"
  done
done
