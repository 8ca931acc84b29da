# mvgformer-train: train MVGFormer, test its best checkpoint on every evaluation set.
#
#   mvgformer-train                                  the CPU main job: synthetic Panoptic rig, CMU0
#   mvgformer-train debug=fdr                        one batch of everything (fast_dev_run)
#   mvgformer-train debug=tiny                       a few-minute end-to-end run with real metrics
#   mvgformer-train experiment=paper trainer=gpu     the published settings (docs/platform.md)
#   mvgformer-train data=panoptic data.shared.root=/data/panoptic experiment=paper trainer=ddp
#   mvgformer-train ckpt_path=RUN/checkpoints/last.ckpt   resume RUN where it stopped (in place)
#   mvgformer-train sweep=queries                    a multirun of conf/sweep/queries.yaml
#
# Every run directory holds .hydra/, train.log, checkpoints/ (best.ckpt, last.ckpt), csv/ logs
# and metrics.json. Model hyper-parameters live in conf/model/, data in conf/data/.
defaults:
  - _self_
  - data: synthetic_cpu
  - model: mvgformer
  - pretrain: packaged
  - trainer: ddp_cpu          # 2 CPU processes (gloo), one thread each: twice the frames per second
  - callbacks: default
  - logger: default
  - paths: default
  - hydra: default
  - experiment: null
  - lever: null               # one change of the recipe (conf/lever/, swept by sweep=recipe)
  - sweep: null
  - debug: null

task_name: train
seed: 42
# the evaluation set and metric that select the best checkpoint (ModelCheckpoint on
# val/<val_set>/<monitor_metric>); every data config names its in-domain evaluation set after the
# training arrangement. MPJPE ranks runs at CPU scale, where AP25 stays 0 for every run;
# experiment=paper monitors the published AP25. The mode follows the metric (min for mpjpe, max
# for ap*, map, recall*); the Optuna sweeper's direction follows the mode. A training set without
# an arrangement (data=synthetic_anyrig: a random rig per frame) validates on its set `anyrig`.
val_set: ${oc.select:data.train.cameras,anyrig}
monitor_metric: mpjpe
monitor_mode: ${mvgformer.mode:${monitor_metric}}
monitor: val/${val_set}/${monitor_metric}
# what main() returns to a sweeper: the best checkpoint's monitored metric by default; a test
# metric (test/<set>/mpjpe) is taken from the test of the best checkpoint
optimized_metric: ${monitor}
sweep_name: adhoc          # names the multirun directory; set by the conf/sweep/ files
resume: false              # a multirun: continue the latest sweep of this name (skip / resume / re-run its jobs)
train: true
test: true
ckpt_path: null            # resume from a Lightning checkpoint (a RUN/checkpoints/*.ckpt resumes RUN in place)
init_ckpt: null            # start from a checkpoint's weights (finetuning; optimizer and epochs start afresh)
