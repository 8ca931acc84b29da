# @package _global_
# The recipe of the packaged any-rig MVGFormer (src/mvgformer/resources/models/, `ckpt=packaged`;
# the shipped file has a lineage of six runs, all recorded in its metadata's initialized_from,
# docs/results.md): today's default decoder from this recipe with data.train.num_frames=4800
# trainer.val_check_interval=1200 at f20eaef on the framing of that time (3-12 m spaces: people
# ~37 px tall), its best validation at 3600 frames; fine-tuned with init_ckpt=that
# data.train.num_frames=1200 model.optim.lr=5e-4 seed=5 at e6ba6d1; fine-tuned again with
# data.train.num_frames=2400 trainer.val_check_interval=600 model.optim.lr=1e-3 seed=6 at
# 047a031 on today's framing (3-6 m spaces framed like the packaged rigs); and once more with
# init_ckpt=packaged data.train.num_frames=4800 trainer.val_check_interval=1200
# model.optim.lr=5e-4 seed=9 at 99353bf (its last.ckpt); then the same with seed=11 at 25f0b6a
# (last.ckpt); then init_ckpt=THAT data.train.num_frames=4800 trainer.val_check_interval=1200
# model.optim.lr=3e-4 seed=12 at 2a501c1 (its best = last checkpoint); shipped with
# final_step=peaks, final_step_iterations=4, final_step_search=limbs (stretch 150 mm) and
# score_evidence=height_seen.
# The CPU model on rig-randomized frames (conf/data/synthetic_anyrig.yaml: a random rig of 3-10
# cameras and a random 3-6 m capture space per frame, no camera of a packaged rig), 100 queries
# (the learning-free proposals in up to 16, the rest a 10 x 10 grid over each frame's space:
# 0.3-0.6 m apart), one process with a rendering
# worker, validation on 50 frames of unseen random rigs every 2400 frames (learning_curve.csv).
#
#   OMP_NUM_THREADS=1 mvgformer-train experiment=anyrig        one core for the model, one worker renders
#   mvgformer-train experiment=anyrig ckpt_path=RUN/checkpoints/last.ckpt   resume an interrupted run
#   python benchmarks/package_model.py RUN                     package it (fp16, metadata, suite metrics)
defaults:
  - override /data: synthetic_anyrig
  - override /trainer: cpu

data:
  train:
    num_frames: 9600
  num_workers: 1
model:
  net:
    num_queries: 100
trainer:
  val_check_interval: 2400
callbacks:
  learning_curve:
    _target_: mvgformer.tasks.learning_curve.LearningCurve
    out: ${paths.output_dir}/learning_curve.csv
