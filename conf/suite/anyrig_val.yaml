# Random rigs of the rig-randomized data's validation seed (conf/data/synthetic_anyrig.yaml's
# val_sets: seed 2, 3-10 cameras, 3-6 m rooms framed like the packaged rigs): where
# evaluation-time settings (final_step, eval_layers, postprocess) are chosen, so that the generalization suite's sets stay unseen.
#
#   mvgformer-eval ckpt=... suite=anyrig_val final_step=peaks
name: anyrig_val
sets:
  anyrig_val:
    _target_: mvgformer.data.AnyRigDataset
    num_frames: ${sources.frames}
    seed: 2
    views_range: [3, 10]
    space_range: [3000.0, 6000.0]
    origin_range: 5000.0
    distance_range: [1.0, 1.9]
    fov_range: [0.5, 1.0]
    scene: {max_people: 5}
tables:
  - title: Random rigs, validation seed
    sets: [anyrig_val]
    metrics: [ap25, ap100, ap150, mpjpe, recall500]
