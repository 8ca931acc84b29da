# @package _global_
# Sweep: the decoder ablation of docs/results.md "A decoder as accurate as its evidence": the
# default decoder (`ref`: proposal-seeded queries, heatmap-times-learned view weights, the
# learning-free last step with its limb search, the evidence ranking) with each of them taken back alone, all of them
# (`published_decoder`), the classifier trained on the step's poses (`quality_step`), the fusion
# trained on occlusion labels (`occlusion_term`) and the other
# view weights (conf/lever/), at the screening budget:
#
#   mvgformer-train sweep=decoder experiment=cpu_sweep
#   mvgformer-train sweep=decoder experiment=cpu_sweep lever=ref,published_decoder seed=1
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      lever: ref,published_decoder,grid,learned_weights,no_step,no_search,no_stretch,score_only,quality_step,occlusion_term,heat_only,heat_gated
sweep_name: decoder
