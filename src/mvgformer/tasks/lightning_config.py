"""``python -m mvgformer.tasks.lightning_config``: rewrite ``conf/trainer/lightning.yaml`` from the
installed Lightning's ``Trainer`` signature (:func:`.config_tools.lightning_config_text`)."""

from .config_tools import lightning_config_text
from .locations import conf_dir

if __name__ == "__main__":
    path = conf_dir() / "trainer" / "lightning.yaml"
    path.write_text(lightning_config_text())
    print(f"wrote {path}")
