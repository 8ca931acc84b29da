"""The learning-free proposal pipeline (heatmap peaks, reprojection association, triangulation,
grouping), shared by the geometric baseline and MVGFormer's proposal-seeded queries."""

from .association import JointPoints, associate
from .grouping import group_persons, tree_order
from .peaks import heatmap_peaks
from .pipeline import Proposals, ProposalSettings, propose

__all__ = [
    "JointPoints",
    "ProposalSettings",
    "Proposals",
    "associate",
    "group_persons",
    "heatmap_peaks",
    "propose",
    "tree_order",
]
