"""The in-domain synthetic test frames of a checkpoint, shared by the diagnostic benchmarks."""

from __future__ import annotations

import argparse
from typing import Any, Dict, Mapping, Optional, Sequence, Tuple

import numpy as np
import torch

from mvgformer.data import AnyRigDataset, SyntheticMultiViewDataset
from mvgformer.tasks.checkpoint import build_module, load_checkpoint
from mvgformer.tasks.eval import training_input_size, training_space


def add_rig_arguments(ap: argparse.ArgumentParser) -> None:
    """``--rig``, ``--cameras``, ``--final-step``, ``--search`` and ``--score-evidence``: the rig a
    diagnosis runs on and the network's evaluation-time settings."""
    ap.add_argument("--rig", default="panoptic", help="panoptic | shelf | campus | anyrig | a calibration file")
    ap.add_argument("--cameras", default=None, help="an arrangement (default CMU0 on panoptic, else all cameras)")
    ap.add_argument("--final-step", default=None, help="none | peaks (default: the checkpoint's model.net.final_step)")
    ap.add_argument(
        "--search", default=None, help="none | limbs (default: the checkpoint's model.net.final_step_search)"
    )
    ap.add_argument("--score-evidence", default=None, help="none | height | height_seen (default: the checkpoint's)")


def diagnosed_module(a: argparse.Namespace) -> Tuple[Dict[str, Any], Any]:
    """The checkpoint ``a.ckpt`` and its module in evaluation mode, on one thread, with the
    evaluation-time settings of :func:`add_rig_arguments` laid over its network."""
    torch.set_num_threads(1)
    ckpt = load_checkpoint(a.ckpt)
    module = build_module(ckpt, ["CMU0"], where=a.ckpt).eval()
    if a.final_step is not None:
        module.net.final_step = a.final_step
    if a.search is not None:
        module.net.final_step_search = a.search
    if a.score_evidence is not None:
        module.net.score_evidence = a.score_evidence
    return ckpt, module


def person_errors(poses: torch.Tensor, gt: torch.Tensor, vis: torch.Tensor) -> torch.Tensor:
    """(N, P) MPJPE (mm, annotated joints) of each of N poses (N, J, 3) to each true person (P, J, 3)."""
    d = (poses[:, None] - gt[None]).norm(dim=-1)  # (N, P, J)
    w = vis[None].float()  # (1, P, J)
    return (d * w).sum(-1) / w.sum(-1).clamp(min=1)


def print_share_table(
    first: str, rows: Mapping[str, Sequence[float]], limits: Sequence[float] = (100, 150, 300)
) -> None:
    """A markdown table: per row, the share of its errors (mm) under each limit and their median."""
    cols = " | ".join(f"under {x:g} mm" for x in limits)
    print(f"| {first} | {cols} | median mm |\n|---|" + "---|" * (len(limits) + 1))
    for name, err in rows.items():
        e = np.array(err)
        print(f"| {name} | " + " | ".join(f"{np.mean(e < x):.3f}" for x in limits) + f" | {np.median(e):.1f} |")


def rig_frames(ckpt: Mapping[str, Any], a: argparse.Namespace) -> Any:
    """:func:`in_domain_frames` of ``a.frames`` / ``a.seed`` on the rig of :func:`add_rig_arguments`."""
    return in_domain_frames(ckpt, a.frames, a.seed, a.rig, a.cameras or ("CMU0" if a.rig == "panoptic" else None))


def in_domain_frames(
    ckpt: Mapping[str, Any], frames: int, seed: int = 1000, rig: str = "panoptic", cameras: Optional[str] = "CMU0"
) -> SyntheticMultiViewDataset:
    """``frames`` synthetic frames of ``rig`` / ``cameras`` (default CMU0; seed 1000: the main
    job's test frames, up to 5 people) at the checkpoint's input size, in its training capture
    space for its training rig, else in the rig's own (the suite's rule)."""
    train_rig, space = training_space(ckpt)
    W, H = training_input_size(ckpt) or (320, 192)
    if rig == "anyrig":  # random rigs of the rig-randomized data (seed 2: its validation seed)
        return AnyRigFrames(AnyRigDataset(num_frames=frames, seed=seed, input_size=[W, H], scene={"max_people": 5}))
    return SyntheticMultiViewDataset(
        rig=rig,
        cameras=cameras,
        num_frames=frames,
        seed=seed,
        input_size=[W, H],
        scene={"max_people": 5},
        space=space if train_rig == rig else None,
    )


class AnyRigFrames:
    """Random-rig frames with the one-rig dataset's ``render(i, labels=True)`` and ``input_size``
    (each frame its own rig, ``AnyRigDataset.frame``)."""

    def __init__(self, data: AnyRigDataset):
        self.data, self.input_size = data, data.input_size

    def __len__(self) -> int:
        return len(self.data)

    def __getitem__(self, index: int) -> dict:
        return self.data[index]

    def render(self, index: int, labels: bool = False):
        return self.data.frame(index).render(index, labels=labels)
