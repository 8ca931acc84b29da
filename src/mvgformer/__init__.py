"""mvgformer.

Importing the package registers the ``mvgformer.*`` OmegaConf resolvers, so configs composed
with Hydra's plain compose API (``initialize_config_dir`` + ``compose("train")``) resolve; the
configs themselves are all files under ``conf/`` and compose with no import at all.
"""

from .tasks import config_tools as _config_tools  # noqa: F401  (registers the resolvers)
