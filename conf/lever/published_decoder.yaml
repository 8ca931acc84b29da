# @package _global_
# Lever of the decoder ablation (conf/sweep/decoder.yaml): the published decoder at the CPU sizes
# (grid queries, learned view weights, no last step, ranked by the score alone): the main job's
# recipe before 2026-12-20
model:
  net:
    query_init: grid
    num_proposals: 0
    proposal_copies: 1
    proposal_jitter: 0.0
    view_weights: learned
    final_step: none
    score_evidence: none
