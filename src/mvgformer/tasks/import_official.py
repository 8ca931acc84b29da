"""``mvgformer-import-official src=mvgformer_q1024_model.pth.tar out=official.ckpt``

Turns the published MVGFormer checkpoint into a checkpoint of this project
(:func:`mvgformer.model.official.load_official` maps every key; unexpected, missing or
mis-shaped keys are an error listing them). The result loads with ``torch.load(weights_only=True)``
in ``mvgformer-eval``, ``mvgformer-suite``, ``mvgformer-compare`` and ``mvgformer-predict``; it
carries the published network config (``conf/model/mvgformer_official.yaml``), post-processing,
input size 960 x 512 and the Panoptic capture space. ``mvgformer-eval ckpt=<the .pth.tar>`` also
converts it on the fly.
"""

from __future__ import annotations

import sys
from typing import Dict, List, Optional, Sequence

from ..checkpoint_format import KEY
from ..model.official import (  # noqa: F401  (the library code; the names stay importable from here)
    PUBLISHED_INPUT_SIZE,
    PUBLISHED_SPACE,
    OfficialCheckpointError,
    looks_official,
    official_checkpoint,
)
from .checkpoint import save_weights


def parse(argv: Sequence[str]) -> Dict[str, str]:
    args: Dict[str, str] = {}
    for token in argv:
        if "=" not in token:
            raise SystemExit(f"mvgformer-import-official: '{token}': arguments are src=FILE out=FILE.ckpt")
        key, value = token.split("=", 1)
        if key not in ("src", "out"):
            raise SystemExit(f"mvgformer-import-official: unknown key '{key}' (src, out)")
        args[key] = value
    missing: List[str] = [k for k in ("src", "out") if k not in args]
    if missing:
        raise SystemExit(f"mvgformer-import-official: {' and '.join(missing)} required: src=FILE out=FILE.ckpt")
    return args


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Console-script entry point."""
    args = parse(list(sys.argv[1:] if argv is None else argv))
    try:
        ckpt = official_checkpoint(args["src"])
    except (OfficialCheckpointError, FileNotFoundError) as exc:
        print(f"mvgformer-import-official: {exc}", file=sys.stderr)
        return 2
    path = save_weights(args["out"], ckpt)
    n = len(ckpt["state_dict"])
    print(f"wrote {path}: {n} tensors, {len(ckpt[KEY]['dropped_official_keys'])} unused official keys dropped")
    return 0


if __name__ == "__main__":
    sys.exit(main())
