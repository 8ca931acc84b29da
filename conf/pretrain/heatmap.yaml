# Backbone pre-training on 2D joint heatmaps (mvgformer.lit.BackbonePretrainModule), run before
# the decoder's training when no cached backbone fits. The cache key hashes the backbone config,
# these settings and the data below: ${paths.cache_dir}/backbones/<key>.pt. The decoder then
# trains on the loaded backbone, frozen (model.net.backbone.frozen).
enabled: true
cache: true              # reuse / write the cache; false: pre-train into the run directory
weights: null            # a backbone state dict to load instead (e.g. published PoseResNet-50 weights)
lr: 1.0e-3
sigma: 2.0               # heatmap Gaussian std, heatmap pixels
max_steps: 400
batch_size: 2
seed: 0
num_workers: 0
accelerator: ${trainer.accelerator}
precision: ${trainer.precision}
progress_bar: true
log_every_n_steps: 20
data:                    # what the backbone learns from (default: the training set)
  train: ${data.train}
  shared: ${data.shared}
  max_people: ${data.max_people}
