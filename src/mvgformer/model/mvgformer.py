"""The MVGFormer network: backbone, queries, decoder layers, between-layer query filtering.

Data flow (``docs/protocol.md`` section 1.1): V views -> backbone features; Q queries of
J joints (appearance embedding + 3D anchors); N decoder layers, each an appearance module and a
geometry module. At evaluation, each layer refines and triangulates only the queries whose score
exceeds ``filter_threshold`` (as published), and the others are dropped: later layers compute
only the queries left (the published code pushes all Q queries through every layer). In
training, every query is classified at every layer and the positive (assigned) queries are
refined and triangulated.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence, Tuple, Union

import torch
from torch import Tensor, nn

from ..data.contract import CAMERA_KEYS
from ..geometry.network_views import VIEW_WEIGHTS
from ..proposals import ProposalSettings, propose
from .backbone import PoseResNet
from .decoder import DecoderLayer, real_entries
from .evidence import SCORE_EVIDENCE, pose_evidence
from .heatmaps import heatmap_evidence
from .limb_search import search_limbs, search_settings
from .losses import inverse_sigmoid
from .outputs import LayerOutput, NetworkOutput
from .peak_snap import check_step_settings, peak_step
from .queries import QueryEmbedding, grid_anchors, mean_pose, noisy_gt_anchors, proposal_anchors
from .sampling import as_rows

QUERY_FLOWS = ("drop", "official")

QUERY_INITS = ("grid", "refine", "gt_noise", "proposals")
HEATMAPS = "heatmaps"  # the name of the heatmap feature level
BACKBONE_PRECISIONS = ("32", "bf16", "auto")
FINAL_STEPS = ("none", "peaks")  # the learning-free last step at evaluation (MVGFormer.peak_step)


def native_bf16(device: torch.device) -> bool:
    """Whether ``device`` computes bfloat16 convolutions natively (AVX512-BF16 / AMX CPUs through
    oneDNN, CUDA GPUs from Ampere on)."""
    if device.type == "cuda":
        return torch.cuda.is_bf16_supported()
    return device.type == "cpu" and bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())


@dataclass
class Encoded:
    """What the backbone gives a forward: the decoder's feature levels and the joint heatmaps."""

    levels: List[Tensor]  # per level (B * V, C, H_l, W_l), projected to d_model
    heatmaps: Optional[Tensor] = None  # (B, V, J, H_h, W_h), where a lever reads them


def _gather_points(x: Tensor, idx: Tensor, num_joints: int) -> Tuple[Tensor, Tensor]:
    """Gather query points. x: (B, Q * J, D); idx: (B, Qa) -> ((B, Qa * J, D), point idx (B, Qa * J))."""
    pts = (idx.unsqueeze(-1) * num_joints + torch.arange(num_joints, device=idx.device)).flatten(1)
    return x.gather(1, pts.unsqueeze(-1).expand(-1, -1, x.shape[-1])), pts


class MVGFormer(nn.Module):
    """Multiple-view geometry transformer.

    Args:
        backbone: a :class:`PoseResNet`.
        num_queries, num_layers, num_joints: Q, N, J.
        d_model, n_heads, n_points, ffn_dim, dropout: decoder sizes (published 256, 8, 8, 1024, 0.1).
        feature_levels: which backbone levels the decoder samples (published (0, 1, 2)): indices
            of the backbone's feature maps, or ``"heatmaps"`` for its joint heatmaps (stride 4).
        fusion, use_ffn, geometry, mask_outside_views, level_correction, offset_scale, offset_query,
            sampling_radius: see :class:`DecoderLayer`.
        triangulation: ``normalized`` (default: conditioned, with validity checks) or
            ``official`` (the published unnormalised float32 SVD DLT, docs/official.md).
        projection: ``masked`` (default: joints behind a camera are outside it) or ``official``
            (the published division by z + 1e-5 without a depth test).
        query_flow: ``drop`` (default: queries below ``filter_threshold`` leave for good) or
            ``official`` (all queries through every layer; the unselected ones output exactly 0,
            which is their next reference; ``active`` is the published selected set).
        share_layers: one set of layer weights used by every layer.
        embedding: ``person`` | ``joint`` | ``human`` (see :class:`QueryEmbedding`).
        query_init: ``grid`` | ``refine`` | ``gt_noise`` | ``proposals``; ``gt_noise_sigma`` in mm.
            ``proposals``: the first ``num_proposals`` query slots start at the learning-free
            pipeline's poses (:func:`~mvgformer.proposals.propose` on the backbone's heatmaps,
            with ``proposal_settings``), the rest (and the slots no proposal fills) on the grid;
            in training each proposal fills ``proposal_copies`` slots, the copies after the
            first shifted by N(0, ``proposal_jitter``) mm.
        view_weights: the triangulation's per-view weights in every layer from
            ``view_weights_from`` on (the earlier ones: ``learned``), see
            :func:`~mvgformer.geometry.network_views.view_weights`; ``heatmap_window`` (odd,
            heatmap pixels) is the neighbourhood whose maximum the evidence reads.
        eval_layers: layer applications at evaluation (None: ``num_layers``); those past the
            last layer apply its weights again (with ``share_layers``: the one shared layer), so
            the refinement can run longer than it was trained.
        final_step: ``none`` or ``peaks``: at evaluation, after the last layer, every joint is
            snapped to its own heatmap's peak near its projection in each view (within
            ``final_step_radius`` heatmap pixels, a Gaussian distance prior of
            ``final_step_sigma``) and triangulated again, weighted by the peak's height
            (``final_step_weights="heatmap"``) or its product with the layer's view confidence
            (``"product"``), ``final_step_iterations`` times
            (:func:`~mvgformer.model.peak_snap.peak_step`); its output is an extra layer.
            Learning-free: it changes no weight and no training step.
        final_step_search: ``none`` or ``limbs``: before the step, limb joints the layers put
            far from their person (an elbow and its wrist on the other arm, ...) are searched for
            on shells around their parent joints by heatmap support across the views
            (:func:`~mvgformer.model.limb_search.search_limbs`, ``final_step_search_settings``
            its :class:`~mvgformer.model.limb_search.LimbSearchSettings`).
        score_evidence: ``none``, ``height`` or ``height_seen``: at evaluation, the final
            output's ``rank_scores`` (what NMS and the ranking use) are its scores times the
            heatmap evidence of its poses (:func:`~mvgformer.model.evidence.pose_evidence`).
        space_center, space_size: default capture space (mm) when a batch has none.
        filter_threshold: between-layer filtering threshold at evaluation (the detections' own
            threshold is ``postprocess.score_threshold``).
        filter_queries: drop low-scoring queries between layers at evaluation.
        backbone_precision: the frozen backbone's forward: ``32`` (float32), ``bf16`` (bfloat16
            autocast; the features differ from float32 by about 1 % of their range) or ``auto``
            (bf16 where the device computes it natively). A frozen backbone always runs in the
            channels-last layout (oneDNN's fast path; the same numbers up to rounding).
    """

    def __init__(
        self,
        backbone: PoseResNet,
        num_queries: int = 1024,
        num_layers: int = 4,
        num_joints: int = 15,
        d_model: int = 256,
        n_heads: int = 8,
        n_points: int = 8,
        ffn_dim: int = 1024,
        dropout: float = 0.1,
        feature_levels: Sequence[Union[int, str]] = (0, 1, 2),
        fusion: str = "mlp",
        use_ffn: bool = True,
        geometry: str = "triangulation",
        mask_outside_views: bool = False,
        level_correction: bool = True,
        share_layers: bool = False,
        embedding: str = "person",
        query_init: str = "grid",
        gt_noise_sigma: float = 100.0,
        space_center: Sequence[float] = (0.0, -500.0, 800.0),
        space_size: Sequence[float] = (8000.0, 8000.0, 2000.0),
        filter_threshold: float = 0.1,
        filter_queries: bool = True,
        undistort_iterations: int = 5,
        triangulation: str = "normalized",
        projection: str = "masked",
        query_flow: str = "drop",
        offset_scale: float = 1.0,
        offset_query: bool = False,
        sampling_radius: float = 1.0,
        backbone_precision: str = "32",
        view_weights: str = "learned",
        view_weights_from: int = 0,
        heatmap_window: int = 3,
        num_proposals: int = 0,
        proposal_copies: int = 1,
        proposal_jitter: float = 0.0,
        proposal_settings: Optional[Dict[str, Union[int, float]]] = None,
        eval_layers: Optional[int] = None,
        final_step: str = "none",
        final_step_weights: str = "product",
        final_step_radius: int = 4,
        final_step_sigma: float = 2.0,
        final_step_iterations: int = 2,
        final_step_search: str = "none",
        final_step_search_settings: Optional[Dict[str, Union[int, float, Sequence[float]]]] = None,
        score_evidence: str = "none",
    ):
        super().__init__()
        if final_step not in FINAL_STEPS:
            raise ValueError(f"final_step must be one of {FINAL_STEPS}, got '{final_step}'")
        check_step_settings(final_step_weights, final_step_radius, final_step_sigma, final_step_iterations)
        self.final_step, self.final_step_weights = final_step, final_step_weights
        self.final_step_radius, self.final_step_sigma = int(final_step_radius), float(final_step_sigma)
        self.final_step_iterations = int(final_step_iterations)
        self.final_step_search = final_step_search
        self.final_step_search_settings = search_settings(final_step_search, final_step_search_settings, num_joints)
        if score_evidence not in SCORE_EVIDENCE:
            raise ValueError(f"score_evidence must be one of {SCORE_EVIDENCE}, got '{score_evidence}'")
        self.score_evidence = score_evidence
        if eval_layers is not None and int(eval_layers) < num_layers:
            raise ValueError(f"eval_layers must be >= num_layers ({num_layers}) or null, got {eval_layers}")
        self.eval_layers = num_layers if eval_layers is None else int(eval_layers)
        if view_weights not in VIEW_WEIGHTS:
            raise ValueError(f"view_weights must be one of {VIEW_WEIGHTS}, got '{view_weights}'")
        if not 0 <= int(view_weights_from) <= num_layers:
            raise ValueError(f"view_weights_from must be a layer index in 0..{num_layers}, got {view_weights_from}")
        if heatmap_window < 1 or heatmap_window % 2 == 0:
            raise ValueError(f"heatmap_window must be odd and >= 1, got {heatmap_window}")
        if query_init == "proposals" and not 0 < num_proposals <= num_queries:
            raise ValueError(
                f"query_init='proposals' needs 0 < num_proposals <= num_queries ({num_queries}), got {num_proposals}"
            )
        if proposal_copies < 1 or proposal_jitter < 0:
            raise ValueError(
                f"proposal_copies must be >= 1 and proposal_jitter >= 0, got {proposal_copies}, {proposal_jitter}"
            )
        known = set(ProposalSettings.__dataclass_fields__)
        unknown = sorted(set(proposal_settings or {}) - known)
        if unknown:
            raise ValueError(f"proposal_settings: unknown key(s) {unknown}; the settings are {sorted(known)}")
        self.proposal_settings = ProposalSettings(**dict(proposal_settings or {}))
        self.view_weights, self.view_weights_from = view_weights, int(view_weights_from)
        self.heatmap_window = int(heatmap_window)
        self.num_proposals, self.proposal_copies = int(num_proposals), int(proposal_copies)
        self.proposal_jitter = float(proposal_jitter)
        if str(backbone_precision) not in BACKBONE_PRECISIONS:
            raise ValueError(f"backbone_precision must be one of {BACKBONE_PRECISIONS}, got '{backbone_precision}'")
        self.backbone_precision = str(backbone_precision)
        if query_init not in QUERY_INITS:
            raise ValueError(f"query_init must be one of {QUERY_INITS}, got '{query_init}'")
        self.backbone = backbone
        self.Q, self.N, self.J, self.C = num_queries, num_layers, num_joints, d_model
        levels = list(feature_levels)
        bad = [
            i
            for i in levels
            if i != HEATMAPS and (not isinstance(i, int) or not 0 <= i < len(backbone.feature_channels))
        ]
        if bad:
            raise ValueError(
                f"feature_levels: {bad} are not backbone levels (0..{len(backbone.feature_channels) - 1}) "
                f"or '{HEATMAPS}'"
            )
        self.feature_levels = tuple(levels)
        channels = [
            backbone.final_layer.out_channels if i == HEATMAPS else backbone.feature_channels[i]
            for i in self.feature_levels
        ]
        self.input_proj = nn.ModuleList(nn.Identity() if c == d_model else nn.Conv2d(c, d_model, 1) for c in channels)
        self.query_embed = QueryEmbedding(embedding, num_queries, num_joints, d_model)
        layer = DecoderLayer(
            d_model,
            n_heads,
            len(self.feature_levels),
            n_points,
            ffn_dim,
            dropout,
            fusion,
            use_ffn,
            geometry,
            mask_outside_views,
            level_correction,
            undistort_iterations,
            offset_scale=offset_scale,
            offset_query=offset_query,
            sampling_radius=sampling_radius,
            triangulation=triangulation,
            projection=projection,
            view_weights=view_weights,
        )
        self.share_layers = share_layers
        self.layers = nn.ModuleList([layer] if share_layers else [copy.deepcopy(layer) for _ in range(num_layers)])
        self.query_init, self.gt_noise_sigma = query_init, gt_noise_sigma
        self.register_buffer("space_center", torch.tensor(space_center, dtype=torch.float32), persistent=False)
        self.register_buffer("space_size", torch.tensor(space_size, dtype=torch.float32), persistent=False)
        self.filter_threshold, self.filter_queries = filter_threshold, filter_queries
        if query_flow not in QUERY_FLOWS:
            raise ValueError(f"query_flow must be one of {QUERY_FLOWS}, got '{query_flow}'")
        self.query_flow = query_flow
        self.register_buffer("prior_pose", mean_pose(), persistent=False)

    @property
    def needs_heatmaps(self) -> bool:
        """Whether a forward reads the backbone's joint heatmaps (a proposal or heatmap lever)."""
        return (
            self.query_init == "proposals"
            or self.final_step != "none"
            or self.score_evidence != "none"
            or (self.view_weights != "learned" and self.view_weights_from < self.N)
        )

    # ------------------------------------------------------------------ inputs
    def encode(self, images: Tensor) -> Encoded:
        """images (B, V, 3, H, W) -> the decoder's levels (per level (B * V, C, H_l, W_l),
        view-major per sample) and, where a lever reads them, the heatmaps (B, V, J, H_h, W_h)."""
        flat = images.flatten(0, 1)  # (B * V, 3, H, W)
        want_heatmaps = HEATMAPS in self.feature_levels or self.needs_heatmaps
        if not self.backbone.frozen:
            feats, hm = self.backbone(flat, heatmaps=want_heatmaps)
        else:  # no gradient: channels-last (and optionally bf16) inference
            if not getattr(self, "_channels_last", False):
                self.backbone.to(memory_format=torch.channels_last)
                self._channels_last = True
            bf16 = self.backbone_precision == "bf16" or (self.backbone_precision == "auto" and native_bf16(flat.device))
            with torch.no_grad(), torch.autocast(flat.device.type, dtype=torch.bfloat16, enabled=bf16):
                feats, hm = self.backbone(flat.contiguous(memory_format=torch.channels_last), heatmaps=want_heatmaps)
            feats = [f.to(images.dtype).contiguous() for f in feats]
            hm = hm.to(images.dtype).contiguous() if hm is not None else None
        levels = [proj(hm if i == HEATMAPS else feats[i]) for proj, i in zip(self.input_proj, self.feature_levels)]
        heatmaps = hm.view(*images.shape[:2], *hm.shape[1:]) if hm is not None and self.needs_heatmaps else None
        return Encoded(levels=levels, heatmaps=heatmaps)  # heatmaps (B, V, J, H_h, W_h)

    def features(self, images: Tensor) -> List[Tensor]:
        """images (B, V, 3, H, W) -> per level (B * V, C, H_l, W_l), view-major per sample."""
        return self.encode(images).levels

    def initial_anchors(self, batch: Dict[str, Tensor], encoded: Optional[Encoded] = None) -> Tensor:
        """(B, Q, J, 3) initial 3D queries in mm, never carrying gradients (``encoded``: the
        forward's backbone outputs, which ``query_init=proposals`` reads; computed if None)."""
        B = batch["images"].shape[0]
        center = batch.get("space_center", self.space_center.expand(B, 3)).float()
        size = batch.get("space_size", self.space_size.expand(B, 3)).float()
        grid = grid_anchors(self.Q, center, size)  # (B, Q, J, 3)
        if self.query_init == "refine":
            if "init_poses" not in batch:
                raise KeyError("query_init='refine' needs batch['init_poses'] (B, Q', J, 3)")
            init = batch["init_poses"].float()[:, : self.Q]
            valid = batch.get("init_valid", torch.ones(init.shape[:2], dtype=torch.bool, device=init.device))
            grid[:, : init.shape[1]] = torch.where(valid[..., None, None], init, grid[:, : init.shape[1]])
            return grid
        if self.query_init == "gt_noise":
            return noisy_gt_anchors(self.Q, batch["poses_3d"].float(), batch["person_valid"], self.gt_noise_sigma, grid)
        if self.query_init == "proposals":
            found = self.proposals(batch, encoded)
            copies = self.proposal_copies if self.training else 1
            return proposal_anchors(
                grid, found.poses, found.valid, found.scores, self.num_proposals, copies, self.proposal_jitter
            )
        return grid

    @torch.no_grad()
    def proposals(self, batch: Dict[str, Tensor], encoded: Optional[Encoded] = None):
        """The learning-free pipeline's poses on this batch (:class:`~mvgformer.proposals.Proposals`)."""
        images = batch["images"]
        if encoded is None or encoded.heatmaps is None:
            _, hm = self.backbone(images.flatten(0, 1), heatmaps=True)  # (B*V, J, H_h, W_h)
            heatmaps = hm.view(*images.shape[:2], *hm.shape[1:])
        else:
            heatmaps = encoded.heatmaps
        H, W = images.shape[-2:]
        return propose(heatmaps.float(), batch, (W, H), self.proposal_settings, self.prior_pose)

    # ------------------------------------------------------------------ forward
    def forward(
        self,
        batch: Dict[str, Tensor],
        pairs: Optional[List[Tuple[Tensor, Tensor]]] = None,
        anchors: Optional[Tensor] = None,
        encoded: Optional[Encoded] = None,
    ) -> NetworkOutput:
        """Run the network.

        Args:
            batch: the data contract (``images``, camera tensors, optional ``space_center`` /
                ``space_size`` (B, 3), ``init_poses`` for refiner mode).
            pairs: training only: per sample (query_ids, person_ids) positive pairs; their
                queries are refined and their per-pair outputs returned for the losses.
            anchors: (B, Q, J, 3) initial queries; default :meth:`initial_anchors` (training
                passes the anchors its assignment was made on, so a random ``query_init``
                such as ``gt_noise`` is drawn once).
            encoded: the backbone's outputs on ``batch["images"]`` (:meth:`encode`), when the
                caller computed them already (training computes them once for the anchors too).
        Returns:
            a :class:`~mvgformer.model.outputs.NetworkOutput`: per layer ``poses_3d``
            (B, Q, J, 3), ``scores`` (B, Q), ``logits`` (B, Q, 2), ``poses_2d`` (B, V, Q, J, 2),
            ``view_conf`` (B, V, Q, J), ``active`` (B, Q) and, with ``pairs``, ``pair_poses_3d``
            (B, R, J, 3) and ``pair_poses_2d`` (B, V, R, J, 2); ``anchors`` (B, Q, J, 3);
            ``pair_batch``, ``pair_person``, ``pair_query``, ``pair_mask`` (B, R).
        """
        images = batch["images"]
        B, V, _, H, W = images.shape
        Q, J, C = self.Q, self.J, self.C
        dev = images.device
        cams = {k: batch[k] for k in CAMERA_KEYS}
        # shared by all layers; rows (channels-last) only for gather sampling (no gradients)
        encoded = self.encode(images) if encoded is None else encoded
        feats = [as_rows(f, rows=not torch.is_grad_enabled()) for f in encoded.levels]
        anchors = (self.initial_anchors(batch, encoded) if anchors is None else anchors).detach()
        evidence = None
        if encoded.heatmaps is not None and self.view_weights != "learned":
            evidence = heatmap_evidence(encoded.heatmaps, self.heatmap_window)  # (B, V, J, H_h, W_h)
        heat_stride = W / evidence.shape[-1] if evidence is not None else 4.0
        pos, tgt = self.query_embed()  # (Q * J, C) each
        pos = pos.unsqueeze(0).expand(B, -1, -1)
        tgt_full = tgt.unsqueeze(0).expand(B, -1, -1).contiguous()
        ref_full = anchors.flatten(1, 2)  # (B, Q * J, 3)

        out = NetworkOutput(layers=[], anchors=anchors)
        refine_idx = None
        if pairs is not None:
            R = max(1, max(int(q.numel()) for q, _ in pairs))
            pair_query = torch.zeros(B, R, dtype=torch.long, device=dev)
            pair_person = torch.zeros(B, R, dtype=torch.long, device=dev)
            pair_mask = torch.zeros(B, R, dtype=torch.bool, device=dev)
            for b, (q, p) in enumerate(pairs):  # per sample: the number of pairs differs
                pair_query[b, : q.numel()] = q
                pair_person[b, : p.numel()] = p
                pair_mask[b, : q.numel()] = True
            refine_idx = pair_query
            out.pair_query, out.pair_person, out.pair_mask = pair_query, pair_person, pair_mask
            out.pair_batch = torch.arange(B, device=dev)[:, None].expand(B, R)

        sel = torch.arange(Q, device=dev).unsqueeze(0).expand(B, Q)  # (B, Qa) active query ids
        active = torch.ones(B, Q, dtype=torch.bool, device=dev)
        scores = torch.zeros(B, Q, device=dev)
        poses_2d = torch.zeros(B, V, Q * J, 2, device=dev)
        view_conf = torch.zeros(B, V, Q * J, device=dev)
        filtering = self.filter_queries and pairs is None and not self.training
        official_flow = filtering and self.query_flow == "official"
        steps = self.eval_layers if pairs is None and not self.training else self.N
        for l in range(steps):
            layer = self.layers[0 if self.share_layers else min(l, self.N - 1)]
            tgt_a, pts = _gather_points(tgt_full, sel, J)
            pos_a, _ = _gather_points(pos, sel, J)
            ref_a, _ = _gather_points(ref_full, sel, J)
            res = layer(
                tgt_a,
                pos_a,
                ref_a,
                feats,
                cams,
                (W, H),
                J,
                refine_idx,
                refine_above=self.filter_threshold if filtering else None,
                zero_unrefined=official_flow,
                heat_evidence=evidence if l >= self.view_weights_from else None,
                heat_stride=heat_stride,
            )
            tgt_full = tgt_full.scatter(1, pts.unsqueeze(-1).expand(-1, -1, C), res.tgt)
            ref_full = ref_full.scatter(1, pts.unsqueeze(-1).expand(-1, -1, 3), res.ref)
            prob_full = torch.zeros(B, Q, 2, device=dev, dtype=res.prob.dtype)
            prob_full = prob_full.scatter(1, sel.unsqueeze(-1).expand(-1, -1, 2), res.prob)
            scores = scores.scatter(1, sel, res.prob[..., 1].to(scores.dtype))
            pair_3d = pair_2d = pair_conf = None
            if official_flow:  # every query stays; outputs of the unselected ones are 0 (3D and 2D)
                real_b, real_r = real_entries(res.refined, res.refined_count)
                queries = res.refined[real_b, real_r]  # (M,) (all queries are in sel: ids as is)
                R = res.refined.shape[1]
                poses_2d = torch.zeros(B, V, Q, J, 2, device=dev)
                poses_2d[real_b, :, queries] = res.uv.view(B, V, R, J, 2).to(poses_2d.dtype)[real_b, :, real_r]
                poses_2d = poses_2d.view(B, V, Q * J, 2)
                view_conf = torch.zeros(B, V, Q, J, device=dev)
                view_conf[real_b, :, queries] = res.conf.view(B, V, R, J).to(view_conf.dtype)[real_b, :, real_r]
                view_conf = view_conf.view(B, V, Q * J)
                active = torch.zeros_like(active)
                active[real_b, queries] = True
            elif pairs is None:
                refined = sel if res.refined is None else sel.gather(1, res.refined)  # (B, R) query ids
                rpts = (refined.unsqueeze(-1) * J + torch.arange(J, device=dev)).flatten(1)  # (B, R * J)
                vpts = rpts.unsqueeze(1).expand(-1, V, -1)
                poses_2d = poses_2d.scatter(2, vpts.unsqueeze(-1).expand(-1, -1, -1, 2), res.uv.to(poses_2d.dtype))
                view_conf = view_conf.scatter(2, vpts, res.conf.to(view_conf.dtype))
                if filtering:  # the queries left: those refined in this layer
                    active = torch.zeros_like(active).scatter_(1, refined, True)
                    sel = refined
            else:
                R = refine_idx.shape[1]
                pair_3d, pair_2d = res.refined_3d.view(B, R, J, 3), res.uv.view(B, V, R, J, 2)
                pair_conf = res.conf.view(B, V, R, J)
            out.layers.append(
                LayerOutput(
                    poses_3d=ref_full.view(B, Q, J, 3),
                    scores=scores.clone(),
                    active=active.clone(),
                    logits=inverse_sigmoid(prob_full),
                    poses_2d=poses_2d.view(B, V, Q, J, 2),
                    view_conf=view_conf.view(B, V, Q, J),
                    pair_poses_3d=pair_3d,
                    pair_poses_2d=pair_2d,
                    pair_view_conf=pair_conf,
                )
            )
        if self.final_step != "none" and pairs is None and not self.training:
            out.layers.append(self.peak_step(out.layers[-1], encoded.heatmaps, cams, (W, H)))
        if self.score_evidence != "none" and pairs is None and not self.training:
            last = out.layers[-1]
            ev = pose_evidence(last.poses_3d, encoded.heatmaps, cams, (W, H), self.score_evidence)  # (B, Q)
            last.rank_scores = last.scores * ev.to(last.scores.dtype)
        return out

    def peak_step(
        self, last: LayerOutput, heatmaps: Tensor, cams: Dict[str, Tensor], net_size: Tuple[int, int]
    ) -> LayerOutput:
        """The learning-free last step (``final_step="peaks"``, evaluation only): the last
        layer's poses re-triangulated from their own heatmap peaks
        (:func:`~mvgformer.model.peak_snap.peak_step`), as an extra layer output with the last
        layer's scores, activity and logits.

        Args:
            last: the last decoder layer's outputs (poses_3d (B, Q, J, 3), view_conf (B, V, Q, J)).
            heatmaps: (B, V, J, H_h, W_h). net_size: (W_n, H_n).
        """
        points, uv, weights = self._step(last.poses_3d, last.view_conf, heatmaps, cams, net_size, last.active)
        return LayerOutput(
            poses_3d=points.to(last.poses_3d.dtype),
            scores=last.scores,
            active=last.active,
            logits=last.logits,
            poses_2d=uv,
            view_conf=weights,
        )

    @torch.no_grad()
    def step_pairs(
        self, layer: LayerOutput, heatmaps: Tensor, cams: Dict[str, Tensor], net_size: Tuple[int, int]
    ) -> Tensor:
        """Training: the poses the learning-free last step makes of a layer's assigned pairs
        (what evaluation reports for those queries), detached.

        Args:
            layer: a training forward's layer (pair_poses_3d (B, R, J, 3), pair_view_conf (B, V, R, J)).
            heatmaps: (B, V, J, H_h, W_h). net_size: (W_n, H_n).
        Returns:
            (B, R, J, 3) mm.
        """
        if self.final_step == "none":
            raise ValueError("the last step's pair poses need model.net.final_step other than 'none'")
        points, _, _ = self._step(layer.pair_poses_3d, layer.pair_view_conf, heatmaps, cams, net_size)
        return points.to(layer.pair_poses_3d.dtype)

    def _step(
        self,
        poses: Tensor,
        view_conf: Tensor,
        heatmaps: Tensor,
        cams: Dict[str, Tensor],
        net_size: Tuple[int, int],
        active: Optional[Tensor] = None,
    ) -> Tuple[Tensor, Tensor, Tensor]:
        """:func:`~mvgformer.model.peak_snap.peak_step` with this network's step settings.

        Args:
            poses: (B, R, J, 3) mm; view_conf: (B, V, R, J); active: (B, R) the poses the limb
                search reads (None: all).
        Returns:
            poses (B, R, J, 3), uv (B, V, R, J, 2), weights (B, V, R, J).
        """
        B, R, J, _ = poses.shape
        V = heatmaps.shape[1]
        if self.final_step_search == "limbs":  # limbs far from their person first (model.limb_search)
            poses, _ = search_limbs(poses, heatmaps, cams, net_size, self.final_step_search_settings, active)
        points, uv, weights = peak_step(
            poses.reshape(B, R * J, 3),  # (B, L, 3)
            view_conf.reshape(B, V, R * J),  # (B, V, L)
            heatmaps,
            cams,
            net_size,
            self.final_step_weights,
            self.final_step_radius,
            self.final_step_sigma,
            self.final_step_iterations,
        )
        return points.view(B, R, J, 3), uv.view(B, V, R, J, 2), weights.view(B, V, R, J)
