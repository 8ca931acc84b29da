# @package _global_
# Sweep: the decoder ablation of docs/results.md "A decoder as accurate as its evidence": each
# lever of the occlusion-aware fusion and the proposal-seeded queries alone, and combined
# (conf/lever/; `ref` changes nothing), at the screening budget:
#
#   mvgformer-train sweep=decoder experiment=cpu_sweep
#   mvgformer-train sweep=decoder experiment=cpu_sweep lever=ref,proposals seed=1
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      lever: ref,heat_product,heat_only,heat_gated,proposals,proposals_product
sweep_name: decoder
