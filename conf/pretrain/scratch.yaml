# Backbone pre-training from scratch (pretrain=scratch) on 2D joint heatmaps (mvgformer.lit.BackbonePretrainModule), run before
# the decoder's training when no cached backbone fits. The cache key hashes the backbone config,
# these settings and the data below: ${paths.cache_dir}/backbones/<key>.pt. The decoder then
# trains on the loaded backbone, frozen (model.net.backbone.frozen).
enabled: true
cache: true              # reuse / write the cache; false: pre-train into the run directory
weights: null            # a backbone state dict to load instead (e.g. published PoseResNet-50 weights)
init: null               # a backbone state dict to start the pre-training from (null: random init)
lr: 5.0e-3               # the peak rate of the one-cycle schedule
schedule: onecycle       # onecycle | constant
foreground_weight: 0.0   # > 0 weights squared errors by 1 + w * target (10 localises sooner but gives
                         # uncalibrated heatmaps with many false peaks: bad for model=baseline)
sigma: 2.0               # heatmap Gaussian std, heatmap pixels
max_steps: 1800
num_frames: 5000         # fresh frames of the training dataset (null: its own num_frames)
batch_size: 2
seed: 0
num_workers: 0           # 1 (with num_threads: 1) renders in a worker beside one compute thread
num_threads: null        # compute threads (null: torch's default); neither changes the weights
accelerator: ${trainer.accelerator}
precision: ${trainer.precision}   # or auto: bf16-mixed where bfloat16 is native (AVX512-BF16 / AMX
                                  # CPUs, Ampere+ GPUs), else 32-true (faster: docs/platform.md)
channels_last: false     # NHWC layout (oneDNN's fast path on CPUs)
progress_bar: true
log_every_n_steps: 20
data:                    # what the backbone learns from (default: the training set)
  train: ${data.train}
  shared: ${data.shared}
  max_people: ${data.max_people}
