# @package _global_
# Lever of the decoder ablation (conf/sweep/decoder.yaml): detections ranked by the classifier's
# score alone (published), not by the score times the heatmap evidence; training is unchanged by it
model:
  net:
    score_evidence: none
