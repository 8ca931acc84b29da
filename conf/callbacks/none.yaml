# No callbacks (no checkpoints, no progress bar); SafeCheckpoint is still added in code.
{}
