# The default: the packaged pre-trained CPU backbone (src/mvgformer/resources/backbones/
# pose_resnet_cpu.pt, trained with conf/pretrain/viewpoints.yaml by mvgformer-pretrain; its
# metadata beside it). Nothing is trained or downloaded. A backbone config that differs from the
# packaged one (model.net.backbone) is an error; pretrain=scratch pre-trains from zero instead,
# pretrain.weights=FILE loads another state dict, pretrain=none keeps the initial weights.
defaults:
  - scratch              # the scratch settings stay visible (and overridable) under pretrain
  - _self_

packaged: true
weights: null            # a file here overrides the packaged weights
