"""Grouping of per-joint 3D points into persons along the kinematic tree.

Persons are seeded by the root joint's points (and by neck points no root claims). Joints are
then attached parent to child: the candidates of each child joint type are assigned to the
persons by the Hungarian method on how far each candidate's distance to the person's parent
joint is from the mean bone length, gated at ``bone_slack`` times that length. A joint that
gets no candidate is placed at its parent plus the mean pose's bone vector and marked missing.
"""

from __future__ import annotations

from typing import List, Sequence, Tuple

import numpy as np
import torch
from scipy.optimize import linear_sum_assignment
from torch import Tensor

from .association import JointPoints

_BIG = 1e9


def tree_order(limbs: Sequence[Tuple[int, int]], root: int, num_joints: int) -> List[Tuple[int, int]]:
    """(parent, child) pairs in breadth-first order from ``root``."""
    adj = {j: [] for j in range(num_joints)}
    for a, b in limbs:
        adj[a].append(b)
        adj[b].append(a)
    order, seen, queue = [], {root}, [root]
    while queue:
        p = queue.pop(0)
        for c in adj[p]:
            if c not in seen:
                seen.add(c)
                order.append((p, c))
                queue.append(c)
    if len(seen) != num_joints:
        raise ValueError(f"the limbs do not connect all {num_joints} joints to the root {root}")
    return order


@torch.no_grad()
def group_persons(
    points: JointPoints,
    mean_pose: Tensor,
    limbs: Sequence[Tuple[int, int]],
    root: int,
    seed_joint: int,
    bone_slack: float = 1.6,
    min_bone_slack_mm: float = 150.0,
) -> Tuple[Tensor, Tensor, Tensor]:
    """Persons from one sample's per-joint points.

    Args:
        points: per-joint 3D points (J, K).
        mean_pose: (J, 3) mm, the mean pose (its bone vectors and lengths are the priors).
        limbs: the joint convention's (a, b) bones. root: the root joint. seed_joint: the joint
            whose unclaimed points also start persons (the neck).
        bone_slack: a child is attached when its distance to the parent is at most
            ``max(bone_slack * L, L + min_bone_slack_mm)``, L the mean bone length.
    Returns:
        poses (P, J, 3) mm, found (P, J) bool (False: filled from the prior), score (P,) in [0, 1]
        (the mean over all J joints of the found joints' candidate scores).
    """
    J = mean_pose.shape[0]
    xyz = points.xyz.double().cpu().numpy()
    sc = points.score.double().cpu().numpy()
    vd = points.valid.cpu().numpy()
    prior = mean_pose.double().cpu().numpy()
    order = tree_order(limbs, root, J)
    seeds = [xyz[root, k] for k in np.nonzero(vd[root])[0]]
    poses = [np.zeros((J, 3)) for _ in seeds]
    found = [np.zeros(J, bool) for _ in seeds]
    score = [np.zeros(J) for _ in seeds]
    for i, k in enumerate(np.nonzero(vd[root])[0]):
        poses[i][root], found[i][root], score[i][root] = xyz[root, k], True, sc[root, k]
    claimed = {j: set() for j in range(J)}
    for parent, child in order:
        cand = np.nonzero(vd[child])[0]
        bone = prior[child] - prior[parent]
        length = np.linalg.norm(bone)
        gate = max(bone_slack * length, length + min_bone_slack_mm)
        if poses and cand.size:
            par = np.stack([p[parent] for p in poses])  # (P, 3)
            dist = np.linalg.norm(xyz[child, cand][None] - par[:, None], axis=-1)  # (P, C)
            cost = np.abs(dist - length)
            cost[dist > gate] = _BIG
            rows, cols = linear_sum_assignment(cost)
            for r_, c_ in zip(rows, cols):
                if cost[r_, c_] < _BIG:
                    k = cand[c_]
                    poses[r_][child], found[r_][child], score[r_][child] = xyz[child, k], True, sc[child, k]
                    claimed[child].add(int(k))
        for i in range(len(poses)):
            if not found[i][child]:
                poses[i][child] = poses[i][parent] + bone
        if parent == root and child == seed_joint:  # unclaimed necks start persons of their own
            for k in cand:
                if int(k) in claimed[child]:
                    continue
                p = np.zeros((J, 3))
                p[child] = xyz[child, k]
                p[root] = xyz[child, k] - bone
                f = np.zeros(J, bool)
                f[child] = True
                s = np.zeros(J)
                s[child] = sc[child, k]
                poses.append(p)
                found.append(f)
                score.append(s)
                claimed[child].add(int(k))
    if not poses:
        return mean_pose.new_zeros(0, J, 3), torch.zeros(0, J, dtype=torch.bool), mean_pose.new_zeros(0)
    poses_t = torch.from_numpy(np.stack(poses)).to(mean_pose.dtype)
    found_t = torch.from_numpy(np.stack(found))
    score_t = torch.from_numpy(np.stack(score).mean(1)).to(mean_pose.dtype)
    return poses_t, found_t, score_t
