# No backbone pre-training: the backbone keeps its initial weights (frozen unless
# model.net.backbone.frozen=false), or pretrain.weights=FILE loads a state dict.
enabled: false
weights: null
