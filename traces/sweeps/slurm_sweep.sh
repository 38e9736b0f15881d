#!/bin/bash
# Runs one sweep as an 8-task Slurm job array (docs/exploration.md, "Sharding on a cluster").
#   sbatch traces/sweeps/slurm_sweep.sh                 # SWEEP=... OUT=... to choose
#   then: ercube sweep-merge $OUT/shard{0..7} --out $OUT/all
#SBATCH --job-name=ercube-sweep
#SBATCH --array=0-7
#SBATCH --cpus-per-task=8
#SBATCH --time=02:00:00
#SBATCH --output=sweep-%A_%a.log
SWEEP=${SWEEP:-traces/sweeps/pe_scaling.toml}
OUT=${OUT:-out/sweep/$(basename "$SWEEP" .toml)}
ercube sweep "$SWEEP" --jobs "$SLURM_CPUS_PER_TASK" --shard "$SLURM_ARRAY_TASK_ID/8" --out "$OUT/shard$SLURM_ARRAY_TASK_ID"
