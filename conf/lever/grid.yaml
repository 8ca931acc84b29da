# @package _global_
# Lever of the decoder ablation (conf/sweep/decoder.yaml): grid queries only (the published query
# initialisation), no proposal-seeded slots
model:
  net:
    query_init: grid
    num_proposals: 0
    proposal_copies: 1
    proposal_jitter: 0.0
