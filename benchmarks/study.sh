#!/usr/bin/env bash
# The generalization study of docs/results.md, end to end, on the built-in synthetic data:
# MVGFormer (the main job), its learned-geometry variant and the learning-free geometric
# baseline, trained on the Panoptic rig's CMU0 (seed 42); all three on the generalization suite
# (mvgformer-compare: table, bar chart, AP25 against the number of cameras); the queries and
# layers sweeps at CPU scale (experiment=cpu_sweep). Wall-clock seconds go to $OUT/times.txt.
#
#   bash benchmarks/study.sh                      # everything into outputs/study/
#   SKIP_MAIN=outputs/train/runs/<run> bash benchmarks/study.sh   # reuse a finished main job
set -euo pipefail
cd "$(dirname "$0")/.."
export OMP_WAIT_POLICY=PASSIVE
BIN=${BIN:-.venv/bin}
OUT=${OUT:-outputs/study}
FRAMES=${FRAMES:-20}          # synthetic frames per suite set
mkdir -p "$OUT"
timed() {
  local name=$1; shift
  local start; start=$(date +%s)
  "$@"
  echo "$name: $(( $(date +%s) - start )) s" | tee -a "$OUT/times.txt"
}
MAIN=${SKIP_MAIN:-$OUT/mvgformer}
if [ -z "${SKIP_MAIN:-}" ]; then
  timed mvgformer "$BIN/mvgformer-train" "hydra.run.dir=$MAIN"
fi
timed learned_geometry "$BIN/mvgformer-train" model=learned_geometry "hydra.run.dir=$OUT/learned_geometry"
timed baseline "$BIN/mvgformer-train" model=baseline "hydra.run.dir=$OUT/baseline"
timed compare "$BIN/mvgformer-compare" \
  "ckpts=[$MAIN/checkpoints/best.ckpt,$OUT/learned_geometry/checkpoints/best.ckpt,$OUT/baseline/checkpoints/best.ckpt]" \
  "labels=[MVGFormer,learned_geometry,geometric_baseline]" suite=generalization "sources.frames=$FRAMES" \
  "table_metrics=[ap25,ap50,ap100,ap150,map,mpjpe,recall500,pcp]" "hydra.run.dir=$OUT/compare"
timed suite "$BIN/mvgformer-suite" "ckpt=$MAIN/checkpoints/best.ckpt" "sources.frames=$FRAMES" "hydra.run.dir=$OUT/suite_mvgformer"
OMP_NUM_THREADS=1 timed sweep_queries "$BIN/mvgformer-train" sweep=queries experiment=cpu_sweep \
  "model.net.num_queries=16,36,64,144,256" "hydra.sweep.dir=$OUT/sweep_queries"
OMP_NUM_THREADS=1 timed sweep_layers "$BIN/mvgformer-train" sweep=layers experiment=cpu_sweep "hydra.sweep.dir=$OUT/sweep_layers"
