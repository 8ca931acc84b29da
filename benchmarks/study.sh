#!/usr/bin/env bash
# The generalization study of docs/results.md, end to end, on the built-in synthetic data:
# MVGFormer (the main job), its learned-geometry variant and the learning-free geometric
# baseline, trained on the Panoptic rig's CMU0 (seed 42); all three on the generalization suite
# (mvgformer-compare: table, bar chart, AP25 against the number of cameras); the queries and
# layers and KNN sweeps at CPU scale (experiment=cpu_sweep); accuracy against occlusion. Wall-clock seconds go to $OUT/times.txt.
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
  echo "$name: $(( $(date +%s) - start )) s" | tee -a "$OUT/times.txt" >&2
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
# the three sweeps at experiment=cpu_sweep (one process, one thread per job): the layers sweep on
# one core while the queries then the KNN sweep share the other
(
  OMP_NUM_THREADS=1 timed sweep_queries "$BIN/mvgformer-train" sweep=queries experiment=cpu_sweep \
    "model.net.num_queries=16,36,64,144" "hydra.sweep.dir=$OUT/sweep_queries"
  OMP_NUM_THREADS=1 timed sweep_knn "$BIN/mvgformer-train" sweep=knn experiment=cpu_sweep \
    "model.assignment.k=1,3,5" "hydra.sweep.dir=$OUT/sweep_knn"
) &
OMP_NUM_THREADS=1 timed sweep_layers "$BIN/mvgformer-train" sweep=layers experiment=cpu_sweep "hydra.sweep.dir=$OUT/sweep_layers" &
wait
# accuracy against occlusion for the three methods, on the in-domain test frames
timed occlusion "$BIN/python" benchmarks/occlusion.py "$MAIN/checkpoints/best.ckpt" \
  "$OUT/learned_geometry/checkpoints/best.ckpt" "$OUT/baseline/checkpoints/best.ckpt" \
  --labels MVGFormer learned_geometry geometric_baseline --frames 60 | tee "$OUT/occlusion.md"
timed diagnose "$BIN/python" benchmarks/diagnose_main_job.py "$MAIN/checkpoints/best.ckpt" --frames 100 | tee "$OUT/diagnose.txt"
