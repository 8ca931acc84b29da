"""A learning-free search for limbs the decoder put far from the person, before the last step.

The last step (:mod:`.peak_snap`) refines each joint within a few heatmap pixels of where the
decoder put it: from the true pose plus 100 mm of noise per coordinate it puts almost every person
under 100 mm. What it cannot mend is a gross error: the people the packaged model misses on CMU0
after the step have one or two limb joints (an elbow and its wrist, a knee, an ankle) 300-1000 mm
off while the rest of the pose is right, most often on the other side's limb, where the backbone's
left heatmap fires too (docs/results.md, "The limb search before the step";
``benchmarks/step_basin.py --failures``).

This search re-seeds such joints along the body's chains, parents first: elbows and knees from
the shoulders and hips, then wrists and ankles from the (possibly re-seeded) elbows and knees.
The candidates for a child joint lie on shells of radius ``radii`` (mm, the lengths a limb can
have) around its parent, in ``directions`` directions spread over the sphere. Each candidate's
support is the mean over all the views of the child's heatmap at its projection (0 in a view it
does not project into), so a candidate must be seen by several views. Only three kinds of joint
are searched (:class:`LimbSearchSettings`): one with no evidence where it is (own support below
``max_own``), which moves where its best candidate's support exceeds its own by ``margin``;
the weaker of a left / right pair within ``collapse`` mm of each other, which moves to its best
candidate at least ``collapse`` mm from the other side; and (``stretch`` > 0) the child of a limb
longer than its mirror limb by more than ``stretch``, which moves to its best candidate of about
the mirror's length. A dense search of every joint would find "ghosts" where other people's
heatmaps cross. The step then refines the moved joints to sub-pixel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Dict, Mapping, Optional, Sequence, Tuple

import torch
from torch import Tensor

from ..geometry.joints import PANOPTIC15
from .evidence import heights_at

# (parent, child) joint names of each stage; a stage's children are searched together
LIMB_STAGES: Tuple[Tuple[Tuple[str, str], ...], ...] = (
    (("l_shoulder", "l_elbow"), ("r_shoulder", "r_elbow"), ("l_hip", "l_knee"), ("r_hip", "r_knee")),
    (("l_elbow", "l_wrist"), ("r_elbow", "r_wrist"), ("l_knee", "l_ankle"), ("r_knee", "r_ankle")),
)
LIMB_SEARCH = ("none", "limbs")
DEFAULT_RADII = (150.0, 200.0, 250.0, 300.0, 350.0, 400.0, 450.0, 500.0, 550.0)
MIRROR = {f"{a}_{j}": f"{b}_{j}" for a, b in (("l", "r"), ("r", "l")) for j in ("elbow", "wrist", "knee", "ankle")}


@dataclass(frozen=True)
class LimbSearchSettings:
    """The search's settings (``model.net.final_step_search_settings``; module doc).

    - ``radii``: candidate limb lengths, mm; ``directions``: candidate directions per length.
    - ``max_own`` / ``margin``: a joint whose own support is below ``max_own`` moves to its best
      candidate where that candidate's support exceeds its own by ``margin``.
    - ``collapse`` / ``min_support``: a left or right joint within ``collapse`` mm of its mirror
      joint (both sides on one limb: the heatmaps of a left joint often fire on the right one), the
      side with the weaker own support moves to its best candidate at least ``collapse`` mm from
      the mirror, where that candidate's support is at least ``min_support``; 0 turns it off.
    - ``stretch``: a limb (parent to child) longer than its mirror limb by more than ``stretch``
      mm moves to its best candidate whose length is within ``stretch / 2`` of the mirror's, where
      that candidate's support is at least ``min_support``; 0 turns it off. A body's left and
      right limbs have one length, so such a child sits on someone else's joint (the decoder put a
      wrist on a neighbour's wrist, where its heatmap fires as strongly), or its mirror is short.
    """

    radii: Tuple[float, ...] = DEFAULT_RADII
    directions: int = 200
    max_own: float = 0.1
    margin: float = 0.2
    collapse: float = 150.0
    min_support: float = 0.15
    stretch: float = 150.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "radii", tuple(float(r) for r in self.radii))
        if len(self.radii) == 0 or min(self.radii) <= 0:
            raise ValueError(f"final_step_search_settings.radii must be positive lengths (mm), got {list(self.radii)}")
        if int(self.directions) < 1:
            raise ValueError(f"final_step_search_settings.directions must be >= 1, got {self.directions}")
        for name in ("max_own", "margin", "collapse", "min_support", "stretch"):
            if float(getattr(self, name)) < 0:
                raise ValueError(f"final_step_search_settings.{name} must be >= 0, got {getattr(self, name)}")


def search_settings(search: str, settings: Optional[Mapping[str, Any]], num_joints: int) -> LimbSearchSettings:
    """The settings of ``final_step_search``, refusing an unknown value, key or joint set."""
    if search not in LIMB_SEARCH:
        raise ValueError(f"final_step_search must be one of {LIMB_SEARCH}, got '{search}'")
    known = set(LimbSearchSettings.__dataclass_fields__)
    unknown = sorted(set(settings or {}) - known)
    if unknown:
        raise ValueError(f"final_step_search_settings: unknown key(s) {unknown}; the settings are {sorted(known)}")
    if search == "limbs" and num_joints != PANOPTIC15.num_joints:
        raise ValueError(
            f"final_step_search='limbs' needs the panoptic15 joints ({PANOPTIC15.num_joints}), got {num_joints}"
        )
    return LimbSearchSettings(**dict(settings or {}))


def sphere_directions(n: int) -> Tensor:
    """(n, 3) unit vectors spread evenly over the sphere (a Fibonacci lattice)."""
    if n < 1:
        raise ValueError(f"limb search: directions must be >= 1, got {n}")
    k = torch.arange(n, dtype=torch.float64) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = math.pi * (1.0 + math.sqrt(5.0)) * k
    rho = (1.0 - z * z).clamp(min=0).sqrt()
    return torch.stack([rho * phi.cos(), rho * phi.sin(), z], -1).float()


@torch.no_grad()
def search_limbs(
    poses: Tensor,
    heatmaps: Tensor,
    cams: Dict[str, Tensor],
    net_size: Tuple[int, int],
    settings: LimbSearchSettings = LimbSearchSettings(),
    active: Optional[Tensor] = None,
) -> Tuple[Tensor, Tensor]:
    """Re-seed limb joints whose heatmap support is poor from their parents (module doc).

    Args:
        poses: (B, Q, J, 3) world mm, panoptic15 joints.
        heatmaps: (B, V, J, H_h, W_h) the backbone's joint heatmaps.
        cams: camera tensors. net_size: (W_n, H_n) network-input pixels.
        settings: :class:`LimbSearchSettings`.
        active: (B, Q) bool, the queries to search (None: all); the others are returned as given.
    Returns:
        poses (B, Q, J, 3) with the moved joints, and moved (B, Q, J) bool.
    """
    B, Q, J, _ = poses.shape
    V = heatmaps.shape[1]

    def support(points: Tensor, joint: Tensor) -> Tensor:
        """(B, N) the mean over all views of each point's joint heatmap; points (B, N, 3), joint (B, N)."""
        value, _ = heights_at(points, joint, heatmaps, cams, net_size)  # (B, V, N)
        return value.sum(1) / V

    def index(names: Sequence[str]) -> Tensor:
        return torch.tensor([PANOPTIC15.index(n) for n in names], device=poses.device)  # (K,)

    flat = poses.float().reshape(B, Q * J, 3).clone()  # point q * J + j
    moved = torch.zeros(B, Q * J, dtype=torch.bool, device=poses.device)
    shells = torch.tensor(settings.radii, device=poses.device)  # (S,)
    dirs = sphere_directions(int(settings.directions)).to(poses.device)  # (D, 3)
    offsets = (shells[:, None, None] * dirs[None]).reshape(-1, 3)  # (C, 3) with C = S * D
    C = offsets.shape[0]
    queries = torch.arange(Q, device=poses.device)[:, None] * J  # (Q, 1)
    for stage in LIMB_STAGES:
        parent, child = index([p for p, _ in stage]), index([c for _, c in stage])  # (K,) each
        mirror = index([MIRROR[c] for _, c in stage])  # (K,)
        mirror_parent = index([("r" if p[0] == "l" else "l") + p[1:] for p, _ in stage])  # (K,)
        K = child.numel()
        at_child, at_parent, at_mirror, at_mirror_parent = (
            (queries + i).reshape(-1) for i in (child, parent, mirror, mirror_parent)
        )  # (Q * K,) each
        current, other = flat[:, at_child], flat[:, at_mirror]  # (B, Q * K, 3) before this stage moves any
        child_of = child.repeat(Q).expand(B, -1)  # (B, Q * K) the joint of each searched point
        own = support(current, child_of)  # (B, Q * K)
        lone = own < settings.max_own  # a joint with no evidence where it is
        lost = torch.zeros_like(lone)  # the weaker of a left / right pair on one limb
        if settings.collapse > 0:
            mirror_of = mirror.repeat(Q).expand(B, -1)
            lost = ((current - other).norm(dim=-1) < settings.collapse) & (own <= support(other, mirror_of))
        stretched = torch.zeros_like(lone)  # a limb longer than its mirror by more than `stretch`
        if settings.stretch > 0:
            length = (current - flat[:, at_parent]).norm(dim=-1)  # (B, Q * K)
            mirror_length = (other - flat[:, at_mirror_parent]).norm(dim=-1)
            stretched = length > mirror_length + settings.stretch
        eligible = lone | lost | stretched  # (B, Q * K): only these read candidates
        if active is not None:  # only the active queries' joints
            eligible &= active.repeat_interleave(K, dim=1)
        E = int(eligible.sum(1).max())
        if E == 0:
            continue
        order = eligible.float().argsort(dim=1, descending=True, stable=True)[:, :E]  # (B, E) eligible first

        def take(x: Tensor) -> Tensor:
            """x (B, Q * K, ...) at the eligible entries: (B, E, ...)."""
            return x.gather(1, order.view(B, E, *([1] * (x.dim() - 2))).expand(B, E, *x.shape[2:]))

        cand = take(flat[:, at_parent])[:, :, None] + offsets  # (B, E, C, 3) shells around the parents
        joints = take(child_of)[..., None].expand(B, E, C)  # (B, E, C)
        cand_support = support(cand.reshape(B, E * C, 3), joints.reshape(B, E * C)).view(B, E, C)
        best, pick = cand_support.max(-1)  # (B, E)
        better = (best > take(own) + settings.margin) & take(lone)
        if settings.collapse > 0:  # the weaker side moves at least `collapse` mm away from the other
            far = (cand - take(other)[:, :, None]).norm(dim=-1) >= settings.collapse  # (B, E, C)
            far_best, far_pick = cand_support.masked_fill(~far, -1.0).max(-1)  # (B, E)
            redo = take(lost) & (far_best >= settings.min_support)
            pick = torch.where(redo, far_pick, pick)
            better = better | redo
        if settings.stretch > 0:  # the longer side moves to a length within stretch / 2 of the mirror's
            radius = shells.repeat_interleave(dirs.shape[0])  # (C,) each candidate's limb length
            plausible = (radius - take(mirror_length)[..., None]).abs() <= settings.stretch / 2  # (B, E, C)
            st_best, st_pick = cand_support.masked_fill(~plausible, -1.0).max(-1)  # (B, E)
            restretch = take(stretched) & (st_best >= settings.min_support) & ~better
            pick = torch.where(restretch, st_pick, pick)
            better = better | restretch
        better = better & take(eligible)  # padding entries (a sample with fewer eligible) never move
        chosen = cand.gather(2, pick[..., None, None].expand(B, E, 1, 3)).squeeze(2)  # (B, E, 3)
        target = at_child[order]  # (B, E) point indices
        flat = flat.scatter(1, target[..., None].expand(B, E, 3), torch.where(better[..., None], chosen, take(current)))
        moved = moved.scatter(1, target, take(moved[:, at_child]) | better)
    return flat.view(B, Q, J, 3), moved.view(B, Q, J)
