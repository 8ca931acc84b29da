"""Hydra entry points (console scripts): train, eval, suite, compare, synth."""
