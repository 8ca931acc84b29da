# The CPU-scale PoseResNet (mvgformer.model.PoseResNet) shared by conf/model/mvgformer.yaml and
# conf/model/baseline.yaml, so the two share the packaged pre-trained backbone (conf/pretrain/packaged.yaml)
# The published backbone (ResNet-50, width 64, 256-channel deconvolutions) is set by
# conf/model/mvgformer_paper.yaml.
_target_: mvgformer.model.PoseResNet
depth: 18                  # 18 | 34 | 50 (published 50)
width: 16                  # first-stage channels (published 64)
deconv_channels: [64, 64, 64]   # (published 256 each)
num_joints: 15
frozen: true               # the decoder trains on a frozen backbone (pre-trained: conf/pretrain)
lateral: true              # U-Net-like lateral connections (not in the published model; localises
                           # joints sooner from scratch: conf/pretrain/scratch.yaml)
