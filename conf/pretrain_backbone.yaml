# mvgformer-pretrain: pre-train the 2D backbone on heatmaps and write its weights with metadata.
#
#   mvgformer-pretrain                                       the packaged CPU backbone's recipe
#   mvgformer-pretrain out=src/mvgformer/resources/backbones/pose_resnet_cpu.pt   re-make the packaged file
#   mvgformer-pretrain pretrain=scratch pretrain.max_steps=200 out=/tmp/bb.pt      any pre-training config
#
# Writes `out` (the backbone state dict, fp16 storage by default) and `out` with .json: the
# backbone and pre-training config, the commit, the command, the time it took and the median 2D
# error of its heatmap maxima on fresh frames of every packaged rig (mvgformer.model.backbone_eval).
# Any run loads the file with pretrain.weights=FILE.
defaults:
  - _self_
  - data: synthetic_cpu     # input size (data.shared) of the frames
  - model: mvgformer        # the backbone config: model.net.backbone
  - pretrain: viewpoints
  - trainer: cpu
  - paths: default
  - hydra: default

task_name: pretrain
seed: 0
out: ${paths.output_dir}/backbone.pt
fp16: true                  # store the weights as float16 (loaded back as float32)
check_frames: 10            # fresh frames per rig for the 2D error in the metadata (0: skip)
