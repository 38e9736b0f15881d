#!/usr/bin/env bash
# Renders the two Fig 6 set-ups with under-, ER and oversampling, each with the high-quality
# reference, and prints a Markdown table of sample counts (counted and Eqs. 10-12), seconds and
# errors. Images land in OUT (default out/fig6) and, with --docs, are copied to docs/img/.
# Usage: host/scripts/fig6_table.sh [ERCUBE] [OUT] [--docs]
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
ercube="${1:-$root/build/host/ercube}"
out="${2:-out/fig6}"
docs="${3:-}"
for setup in fig6-left fig6-right; do
  for method in under er over; do
    "$ercube" render "$root/traces/scenes/$setup.toml" --method "$method" --reference --out "$out/$setup-$method" >/dev/null 2>&1
    if [ "$docs" = "--docs" ]; then
      cp "$out/$setup-$method/image.png" "$root/docs/img/$setup-$method.png"
      cp "$out/$setup-$method/difference.png" "$root/docs/img/$setup-$method-diff.png"
    fi
  done
  [ "$docs" = "--docs" ] && cp "$out/$setup-er/reference.png" "$root/docs/img/$setup-reference.png"
done
/usr/bin/python3 - "$out" <<'PY'
import json, sys
out = sys.argv[1]
print("| set-up | method | samples | Eqs. 10-12 | ratio | seconds | M samples/s | rmse | psnr dB | max | rmse front half | rmse rear half |")
print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
for setup in ["fig6-left", "fig6-right"]:
    for method in ["under", "er", "over"]:
        r = json.load(open(f"{out}/{setup}-{method}/report.json"))
        e = r["error"]
        print(f"| {setup} | {method} | {r['samples_total']:,} | {r['predicted_samples_total']:,.0f} | "
              f"{r['samples_total']/r['predicted_samples_total']:.3f} | {r['seconds']:.2f} | "
              f"{r['samples_per_second']/1e6:.1f} | {e['rmse']:.2f} | {e['psnr_db']:.1f} | {e['max_abs']:.0f} | "
              f"{e['front_half']['rmse']:.2f} | {e['rear_half']['rmse']:.2f} |")
PY
