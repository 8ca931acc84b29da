"""mvgformer."""
