#!/usr/bin/env bash
# Regenerates every figure and table of docs/paper-reproduction.md from traces/scenes: renders
# (golden model, with the high-quality reference), array simulations for the cycle figures,
# `ercube info` for the sample-count formulas, then host/scripts/reproduce_paper.py for the
# tables, plots, montages and the document itself (images into docs/img/repro/).
# Usage: host/scripts/reproduce_paper.sh [ERCUBE] [OUT]     (30 minutes on a busy 2-vCPU VM, 2026-12-17)
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
ercube="$(realpath "${1:-$root/build/host/ercube}")"
out="$(realpath -m "${2:-out/repro}")"
sc="$root/traces/scenes"
mkdir -p "$out"
log="$out/commands.txt"
: >"$log"
run() {  # run NAME ARGS...: one ercube command, logged, output folder $out/NAME
  local name="$1"; shift
  echo "ercube $* --out \$OUT/$name" >>"$log"
  "$ercube" "$@" --out "$out/$name" >"$out/$name.stdout" 2>"$out/$name.stderr" || { cat "$out/$name.stderr"; exit 1; }
}
t0=$(date +%s)

# Figs 1, 6, 7, 8, 10 and the MRI head: renders with the reference.
for m in under er over; do
  run neuron-$m render "$sc/neuron.toml" --method $m --reference
  run fig6-left-$m render "$sc/fig6-left.toml" --method $m --reference
  run fig6-right-$m render "$sc/fig6-right.toml" --method $m --reference
  run fig7-left-$m render "$sc/fig7-left.toml" --method $m --reference
  run mri-head-$m render "$sc/mri-head.toml" --method $m --reference
done
# Fig 8's comparator (§3.1): ER's rear lattice on every slice, one Bartlett filter as wide as the cascade.
run fig7-left-over-bartlett render "$sc/fig7-left.toml" --method over-bartlett --reference
for m in er-box novins; do  # Fig 10 and the §4 comparison
  run fig6-left-$m render "$sc/fig6-left.toml" --method $m --reference
  run fig7-left-$m render "$sc/fig7-left.toml" --method $m --reference
  run neuron-$m render "$sc/neuron.toml" --method $m --reference
done
# Fig 10 and §2.3 re-scored against a better-filtered reference: Gaussian pixel filter (sigma 0.5
# pixel over 2 x 2 pixels), 8 x 8 rays per pixel (the 4 x 4 box reference above shows moire).
for s in fig6-left fig7-left; do
  run $s-refg8 render "$sc/$s.toml" --method er --reference -p 'reference.filter="gaussian"' -p reference.supersample=8
done
echo "renders done: $(( $(date +%s) - t0 )) s" >&2

# §3.1 Eq. 7: an impulse at the rear of region k (e_z = 4: regions [0,3], [4,11], [12,27], [28,59]),
# j voxels right of the eye's ray 0, so that it is sampled by (about) level-k ray j. The volume's
# centre holds the impulse, so its size places it: depth 2z puts it in slice z, width 32 + 2j at
# x = 16 + j. One nonzero slice: the compositing is exactly linear. Baseplane ray 0 then reads the
# cascaded weight of child j, which Eq. 7 says is the Bartlett filter of width 2^k.
for zk in 3:0 11:1 27:2 59:3; do
  z=${zk%:*}; k=${zk#*:}
  for j in $(seq 0 $((1 << k))); do
    run impulse-k$k-j$j render -p 'volume.generator="impulse"' -p "volume.size=[$((32 + 2 * j)),32,$((2 * z))]" \
      -p 'camera.eye=[16,16,-4]' -p 'camera.look_at=[16,16,16]' -p camera.fov_deg=160 -p 'camera.image=[64,64]' \
      -p 'transfer.points=[[0,1,1,1,0],[1,1,1,1,0.25]]' -p light.ambient=1 -p light.diffuse=0 -p light.specular=0 \
      -p datapath.color_bits=12 -p datapath.alpha_bits=12 -p datapath.buffer_bits=20 --method er
    # The same impulse through one Bartlett filter of width 2^k (over-bartlett), for the comparison.
    run impulse-ob-k$k-j$j render -p 'volume.generator="impulse"' -p "volume.size=[$((32 + 2 * j)),32,$((2 * z))]" \
      -p 'camera.eye=[16,16,-4]' -p 'camera.look_at=[16,16,16]' -p camera.fov_deg=160 -p 'camera.image=[64,64]' \
      -p 'transfer.points=[[0,1,1,1,0],[1,1,1,1,0.25]]' -p light.ambient=1 -p light.diffuse=0 -p light.specular=0 \
      -p datapath.color_bits=12 -p datapath.alpha_bits=12 -p datapath.buffer_bits=20 --method over-bartlett
  done
done

# Fig 9 and §3.3: eye distance e_z from N/16 to 4N, the image plane on the front face
# (fov = 2 atan(N / (2 e_z))), full Phong shading (the scene's light), the 125^3 neuron: golden
# model renders, `ercube info` counts, and the array (16 PEs) for the cycles. The array model runs
# about 1 M samples per wall second, so the whole set (about 115 M samples) takes about 2 minutes.
fovOf() { /usr/bin/python3 -c "import math,sys; print(round(2*math.degrees(math.atan($1/(2*$2))),4))"; }
n=125
for frac in 0.0625 0.125 0.25 0.5 1 2 4; do
  ez=$(/usr/bin/python3 -c "print($n*$frac)")
  c=$(/usr/bin/python3 -c "print(($n-1)/2)")
  fov=$(fovOf $n $ez)
  p=(-p "volume.size=[$n,$n,$n]" -p "camera.eye=[$c,$c,-$ez]" -p "camera.look_at=[$c,$c,$c]" -p "camera.fov_deg=$fov")
  "$ercube" info "$sc/neuron.toml" "${p[@]}" --json >"$out/info-n$n-f$frac.json"
  echo "ercube info neuron.toml ${p[*]} --json" >>"$log"
  for m in under er over; do
    run fig9-n$n-f$frac-$m render "$sc/neuron.toml" "${p[@]}" --method $m
    run sim9-n$n-f$frac-$m sim "$sc/neuron.toml" "${p[@]}" --method $m --pes 16
  done
done
echo "fig 9 done: $(( $(date +%s) - t0 )) s" >&2

# §4 timing, one run: ER, over, novins on the neuron (125^3, e_z = 40) and fig7-left, with 1 and
# 2 threads, three repetitions each (the fastest is kept).
for rep in 1 2 3; do
  for t in 1 2; do
    for m in under er over novins er-box; do
      run t4-neuron-$m-t$t-r$rep render "$sc/neuron.toml" --method $m -p render.threads=$t
      run t4-fig7-$m-t$t-r$rep render "$sc/fig7-left.toml" --method $m -p render.threads=$t
    done
  done
done
echo "timing done: $(( $(date +%s) - t0 )) s" >&2

{ echo "nproc: $(nproc)"; lscpu | grep -E 'Model name|^CPU\(s\)|Thread|MHz' ; echo "total_seconds: $(( $(date +%s) - t0 ))"; } >"$out/machine.txt"
/usr/bin/python3 "$root/host/scripts/reproduce_paper.py" "$out" "$root"
