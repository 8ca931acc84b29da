# The recipe of the packaged CPU backbone (src/mvgformer/resources/backbones/): the scratch
# pre-training on frames from many viewpoints (mvgformer.data.ViewpointMixDataset): every camera
# of the Panoptic, Shelf and Campus rigs, three at a time, and 32 rigs of three random virtual
# cameras, interleaved frame by frame. Run by mvgformer-pretrain (conf/pretrain_backbone.yaml);
# as a pretrain group of mvgformer-train it pre-trains into the cache like pretrain=scratch.
defaults:
  - scratch
  - _self_

max_steps: 9000
batch_size: 4            # frames of 3 views: 12 images per step
num_frames: null         # the mix's own num_frames
num_workers: 1           # render in a worker beside one compute thread
num_threads: 1
channels_last: true
data:
  train: ${pretrain.mix}
mix:                     # the frames (pretrain.data.train)
    _target_: mvgformer.data.ViewpointMixDataset
    rigs: [panoptic, shelf, campus]
    views: 3
    virtual_rigs: 32
    num_frames: 200000   # fresh frames (more than max_steps x batch_size)
    seed: 0
    scene: {max_people: 5}
