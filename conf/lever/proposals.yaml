# @package _global_
# Lever of the decoder ablation (conf/sweep/decoder.yaml): the learning-free pipeline's poses seed up to 16 of the queries (2 jittered copies each in training), the grid the rest
model:
  net:
    query_init: proposals
    num_proposals: 16
    proposal_copies: 2
    proposal_jitter: 100.0
