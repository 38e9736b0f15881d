#!/usr/bin/env bash
# Instruction and cache profile of the array on one frame (docs/performance.md, "Where a
# sample's time goes"). Deterministic, unlike wall time on a shared machine: callgrind counts the
# instructions inside Array::run, cachegrind simulates L1 and a 512 KiB last level (one core's L2
# here) over the whole process.
#
#   host/scripts/profile_array.sh [ERCUBE] [N] [PES]    # default build/host/ercube 48 16: ~1 min
#
# Prints the instructions in Array::run, per sample and per stage (inclusive), the channel words
# per sample, and (N <= 96 only: it is slow) the L1 and L2 data misses per sample.
set -euo pipefail
ERCUBE=${1:-build/host/ercube}
N=${2:-48}
PES=${3:-16}
command -v valgrind > /dev/null || { echo "profile_array.sh: valgrind is not installed (apt-get install valgrind)" >&2; exit 69; }
OUT=$(mktemp -d)
trap 'rm -rf "$OUT"' EXIT
C=$((N / 2)); E=$((N / 4))
SCENE=(-p volume.generator=\"checker\" -p "volume.size=[$N,$N,$N]" -p "camera.eye=[$C,$C,-$E]" -p "camera.look_at=[$C,$C,$C]"
       -p "camera.image=[$N,$N]" --pes "$PES")
valgrind --tool=callgrind --toggle-collect='ercube::rtl::Array::run*' --callgrind-out-file="$OUT/cg" \
  "$ERCUBE" sim "${SCENE[@]}" --out "$OUT/sim" > "$OUT/cg.log" 2>&1
/usr/bin/python3 - "$OUT" <<'PY'
import json, re, subprocess, sys
out = sys.argv[1]
c = json.load(open(f"{out}/sim/stats.json"))["counters"]
samples = sum(v for k, v in c.items() if k.endswith(".interp.samples"))
words = sum(v for k, v in c.items() if k.startswith("array.pe[") and k.endswith(".words"))
ann = subprocess.run(["callgrind_annotate", "--inclusive=yes", f"{out}/cg"], capture_output=True, text=True).stdout
total = int(re.search(r"([\d,]+) \(100.0%\)\s+PROGRAM TOTALS", ann).group(1).replace(",", ""))
print(f"samples {samples}, render cycles {c['kernel.cycles']}, evaluations {c['kernel.evaluations']}")
print(f"Array::run: {total:,} instructions, {total / samples:.0f} a sample; {words / samples:.2f} channel words a sample")
# A stage module's evaluate, or a kind's (Classify and Shade: sim::Kind<ercube::rtl::LutStages<...> >).
for stage in ["Link", "Interp", "Composite", "Gradient", "PipelineStage", "LutStages", "VoxelMemory", "Fetch", "Merge", "Readout"]:
    pattern = r"([\d,]+) \([ \d.]+%\)\s+\S*ercube::rtl::" + stage + (r"<.*>\s*>::evaluate" if stage == "LutStages" else r"::evaluate")
    n = sum(int(m.group(1).replace(",", "")) for m in re.finditer(pattern, ann))
    if n:
        print(f"  {stage:14s} {n / samples:6.0f} a sample ({100 * n / total:4.1f} %)")
PY
if [ "$N" -le 96 ]; then
  valgrind --tool=cachegrind --cache-sim=yes --LL=524288,8,64 --cachegrind-out-file="$OUT/cgr" \
    "$ERCUBE" sim "${SCENE[@]}" --out "$OUT/sim2" > "$OUT/cgr.log" 2>&1
  /usr/bin/python3 - "$OUT" <<'PY'
import json, re, sys
out = sys.argv[1]
c = json.load(open(f"{out}/sim2/stats.json"))["counters"]
samples = sum(v for k, v in c.items() if k.endswith(".interp.samples"))
log = open(f"{out}/cgr.log").read()
d1 = int(re.search(r"D1  misses:\s+([\d,]+)", log).group(1).replace(",", ""))
ll = int(re.search(r"LLd misses:\s+([\d,]+)", log).group(1).replace(",", ""))
print(f"whole process: {d1 / samples:.0f} L1 and {ll / samples:.1f} L2 (512 KiB) data misses a sample")
PY
fi
