# @package _global_
# Sweep: the training camera arrangement (synthetic Panoptic rig); every job is tested on CMU0-CMU4
#
#   mvgformer-train sweep=arrangement                                  # on the CPU defaults, one job at a time
#   mvgformer-train sweep=arrangement debug=tiny                       # a quick look
#   mvgformer-train sweep=arrangement experiment=paper trainer=ddp trainer.devices=8 hydra/launcher=slurm
#
# A multirun (hydra.mode: MULTIRUN, no -m needed); jobs in
# <repo>/outputs/train/multiruns/arrangement/<time>/<job>, with summary.csv and summary.md there (one row
# per job: overrides, objective = the best checkpoint's monitored metric (val MPJPE; AP25 under
# experiment=paper), test metrics; failed jobs marked). Compare the
# jobs' best checkpoints on a suite: mvgformer-compare multirun=<that directory> suite=generalization
# Each job validates on its own arrangement (val_set follows data.train.cameras). The sets
# below are synthetic (the frames of conf/data/synthetic.yaml's CMU0 test set, other cameras).
data:
  eval_sets:
    CMU1: {_target_: mvgformer.data.SyntheticMultiViewDataset, rig: panoptic, cameras: CMU1, num_frames: 100, seed: 1000, scene: {max_people: 5}}
    CMU2: {_target_: mvgformer.data.SyntheticMultiViewDataset, rig: panoptic, cameras: CMU2, num_frames: 100, seed: 1000, scene: {max_people: 5}}
    CMU3: {_target_: mvgformer.data.SyntheticMultiViewDataset, rig: panoptic, cameras: CMU3, num_frames: 100, seed: 1000, scene: {max_people: 5}}
    CMU4: {_target_: mvgformer.data.SyntheticMultiViewDataset, rig: panoptic, cameras: CMU4, num_frames: 100, seed: 1000, scene: {max_people: 5}}

  val_sets:                # each job selects on other frames of its own arrangement, never the test frames
    CMU1: {seed: 2000}
    CMU2: {seed: 2000}
    CMU3: {seed: 2000}
    CMU4: {seed: 2000}

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      data.train.cameras: CMU0,CMU1,CMU2,CMU3,CMU4
sweep_name: arrangement
