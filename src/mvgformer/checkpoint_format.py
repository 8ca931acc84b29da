"""The mvgformer checkpoint format's constants, shared by the checkpoint code of the tasks and
the import of the published weights (:mod:`mvgformer.model.official`)."""

FORMAT_VERSION = 1
KEY = "mvgformer"  # the checkpoint entry holding the format version and the run config
METRIC_STATE_PREFIXES = ("ap.", "pcp.")  # torchmetrics states in a state dict: not weights


def is_metric_state(key: str) -> bool:
    """Whether a state-dict key is a torchmetrics state (``ap.0.*``, ``pcp.0.*``), not a weight."""
    return key.startswith(METRIC_STATE_PREFIXES)
