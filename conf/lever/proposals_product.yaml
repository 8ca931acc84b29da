# @package _global_
# Lever of the decoder ablation (conf/sweep/decoder.yaml): proposals (lever proposals) and heatmap-times-learned view weights (lever heat_product)
model:
  net:
    query_init: proposals
    num_proposals: 16
    proposal_copies: 2
    proposal_jitter: 100.0
    view_weights: product
