#!/usr/bin/env bash
# What each bound of the bounded array costs in cycles (docs/exploration.md, "Buffer sizing"):
# the 128^3 checker (Fig 6 left, downscaled: eye 32 in front, 127 deg, 128 x 128 image), ER,
# P = 64, at the defaults and with one bound relaxed at a time. Prints one line per run:
# name, cycles_render, cycles_render / (samples / P), bit_exact. Two runs at a time.
set -euo pipefail
cd "$(dirname "$0")/../.."
ercube=${ERCUBE:-./build/host/ercube}
out=${1:-/tmp/ercube-bound-costs}
mkdir -p "$out"
base=(traces/scenes/fig6-left.toml -p 'volume.size=[128,128,128]' -p 'camera.eye=[64,64,-32]'
      -p 'camera.look_at=[64,64,64]' -p 'camera.image=[128,128]' --pes 64)
run() {
  local name=$1
  shift
  "$ercube" sim "${base[@]}" "$@" --out "$out/$name" >/dev/null
  python3 -c "
import json; r = json.load(open('$out/$name/report.json'))
print(f\"{'$name':<24} {r['cycles_render']:>9} {r['cycles_over_samples_per_pe']:.3f} {r['bit_exact']}\")"
}
run defaults & run outbox_depth_4096 -p arch.outbox_depth=4096 & wait
run link_queue_depth_4096 -p arch.link_queue_depth=4096 & run buffer_ports_16 -p arch.buffer_ports=16 & wait
run link_width_64 -p arch.link_width=64 & run fifo_depth_4096 -p arch.fifo_depth=4096 & wait
run link_width_4 -p arch.link_width=4 & run link_queue_depth_2 -p arch.link_queue_depth=2 & wait
run all_relaxed -p arch.outbox_depth=4096 -p arch.link_queue_depth=4096 -p arch.buffer_ports=16 \
    -p arch.link_width=64 -p arch.fifo_depth=4096
