"""LightningModules: MVGFormer training / evaluation, and the backbone's 2D pre-training task.

The network is described by a plain dict (``net``, Hydra ``_target_`` style) that is stored in
the checkpoint's hyper-parameters, so a checkpoint rebuilds its model with nothing else and
loads with ``torch.load(weights_only=True)``.
"""

from __future__ import annotations

from typing import Any, Dict, Mapping, Optional, Sequence

import lightning as L
import torch
import torch.nn.functional as F
from hydra.utils import instantiate
from torch import Tensor

from .data.contract import CAMERA_KEYS
from .geometry import PANOPTIC15, SHELF14, convert_joints
from .metrics import PCP, PoseAP
from .model import assign, gaussian_heatmaps, layer_losses, postprocess, total_loss
from .model.backbone import PoseResNet
from .options import AssignmentOptions, LossOptions, OptimOptions, OptionsError, PostprocessOptions


def _plain(obj: Any) -> Any:
    """OmegaConf containers -> plain Python (for checkpoints)."""
    try:
        from omegaconf import DictConfig, ListConfig, OmegaConf

        if isinstance(obj, (DictConfig, ListConfig)):
            return OmegaConf.to_container(obj, resolve=True)
    except ImportError:  # pragma: no cover
        pass
    return obj


def _num_persons(batch: Mapping[str, Tensor]) -> float:
    """Ground-truth persons in the global batch per process (the published normaliser), >= 1."""
    n = batch["person_valid"].sum().float()
    if torch.distributed.is_available() and torch.distributed.is_initialized():
        torch.distributed.all_reduce(n)
        n = n / torch.distributed.get_world_size()
    return float(n.clamp(min=1.0))


def _one_cycle(opt: torch.optim.Optimizer, max_lr, total_steps: int, pct_start: float) -> Dict[str, Any]:
    """Lightning's optimizer config with a one-cycle schedule stepped every batch: warm-up over
    ``pct_start`` of ``total_steps``, then cosine annealing to ~0 (``max_lr`` per group or one)."""
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=max_lr, total_steps=total_steps, pct_start=pct_start)
    return {"optimizer": opt, "lr_scheduler": {"scheduler": sched, "interval": "step"}}


class MVGFormerModule(L.LightningModule):
    """Train and evaluate MVGFormer.

    Args:
        net: the network config (a dict with ``_target_``), e.g. from ``conf/model/``.
        eval_sets: names of the evaluation sets, in dataloader order; a set whose name is in
            ``pcp_sets`` also gets PCP (14-joint Shelf/Campus protocol).
        loss: ``weights`` {loss_3d, loss_2d, loss_ce} and ``layer_weighting``.
        assignment: ``method`` (knn | hungarian) and ``k``.
        optim: ``optimizer`` (adam | adamw), ``lr``, ``weight_decay``, ``offset_lr_mult``,
            ``milestones``, ``gamma`` or ``cosine_t_max``.
        postprocess: ``score_threshold``, ``nms``, ``dist_thr``, ``num_nearby_joints``,
            ``max_detections``.
        pcp_sets: evaluation sets scored with PCP too; ``pcp_actors`` actors per set.
    """

    def __init__(
        self,
        net: Dict[str, Any],
        eval_sets: Sequence[str] = ("val",),
        loss: Optional[Dict[str, Any]] = None,
        assignment: Optional[Dict[str, Any]] = None,
        optim: Optional[Dict[str, Any]] = None,
        postprocess: Optional[Dict[str, Any]] = None,
        pcp_sets: Sequence[str] = (),
        pcp_actors: int = 4,
    ):
        super().__init__()
        net, loss, assignment, optim, postprocess = map(_plain, (net, loss, assignment, optim, postprocess))
        self.save_hyperparameters(
            {
                "net": net,
                "eval_sets": list(_plain(eval_sets)),
                "loss": loss or {},
                "assignment": assignment or {},
                "optim": optim or {},
                "postprocess": postprocess or {},
                "pcp_sets": list(_plain(pcp_sets)),
                "pcp_actors": pcp_actors,
            }
        )
        self.net = instantiate(net, _convert_="all")
        # the defaults of each group live in mvgformer.options (unknown keys raise there)
        self.loss_cfg = LossOptions.parse(loss).as_dict()
        if self.loss_cfg["quality_from"] == "step" and getattr(self.net, "final_step", "none") == "none":
            raise OptionsError(
                "model.loss.quality_from: 'step' needs the learning-free last step (model.net.final_step), "
                f"got final_step '{getattr(self.net, 'final_step', 'none')}'"
            )
        self.assign_cfg = AssignmentOptions.parse(assignment).as_dict()
        self.optim_cfg = OptimOptions.parse(optim).as_dict()
        self.post_cfg = PostprocessOptions.parse(postprocess).as_dict()
        self.eval_sets = list(eval_sets)
        # metrics per evaluation set, by position (set names may clash with Module attributes)
        self.ap = torch.nn.ModuleList(PoseAP() for _ in self.eval_sets)
        self.pcp_sets = [s for s in pcp_sets if s in self.eval_sets]
        self.pcp = torch.nn.ModuleList(PCP(num_actors=pcp_actors) for _ in self.pcp_sets)

    # ------------------------------------------------------------------ training
    def training_step(self, batch: Dict[str, Tensor], batch_idx: int) -> Tensor:
        encoded = self.net.encode(batch["images"])
        anchors = self.net.initial_anchors(batch, encoded)
        pairs = assign(
            anchors, batch["poses_3d"], batch["person_valid"], self.assign_cfg["method"], self.assign_cfg["k"]
        )
        out = self.net(batch, pairs, anchors=anchors, encoded=encoded)  # the anchors the assignment was made on
        num = _num_persons(batch)
        B, Q = anchors.shape[:2]
        positives = torch.zeros(B, Q, device=anchors.device)
        for b, (q, _) in enumerate(pairs):  # per sample
            positives[b, q] = 1.0
        # quality targets on the last layer (quality_layers: last): its scores rank the detections,
        # while the earlier layers' scores decide the between-layer filtering and keep the published
        # binary targets; quality_layers: all gives every layer the quality targets
        tau = self.loss_cfg["quality_tau"] if self.loss_cfg["ce_target"] == "quality" else None
        N = len(out.layers)
        every = self.loss_cfg["quality_layers"] == "all"
        judged = None  # quality_from: step, the last layer's quality is that of the step's poses
        if tau is not None and self.loss_cfg["quality_from"] == "step":
            H, W = batch["images"].shape[-2:]
            cams = {k: batch[k] for k in CAMERA_KEYS}
            judged = self.net.step_pairs(out.layers[-1], encoded.heatmaps, cams, (W, H))  # (B, R, J, 3)
        per_layer = [
            layer_losses(
                l,
                batch,
                out.pair_batch,
                out.pair_person,
                out.pair_mask,
                positives,
                num,
                out.pair_query,
                tau if (i == N - 1 or every) else None,
                judged if i == N - 1 else None,
            )
            for i, l in enumerate(out.layers)
        ]
        losses = total_loss(per_layer, self.loss_cfg["weights"], self.loss_cfg["layer_weighting"])
        bs = batch["images"].shape[0]
        self.log("train/loss", losses["loss"], prog_bar=True, batch_size=bs)
        self.log_dict({f"train/{k}": v for k, v in losses.items() if k != "loss"}, batch_size=bs)
        return losses["loss"]

    # ------------------------------------------------------------------ evaluation
    def predict_poses(self, batch: Dict[str, Tensor]) -> Dict[str, Tensor]:
        """Final-layer predictions after threshold and NMS: pred_poses (B, K, J, 3), pred_scores,
        pred_valid, pred_queries (B, K) (the query of each detection, -1 where invalid), and the
        raw network output under ``raw``."""
        out = self.net(batch)
        last = out.last
        p, s, v, q = postprocess(
            last.poses_3d,
            last.scores,
            last.active,
            self.post_cfg["score_threshold"],
            self.post_cfg["nms"],
            self.post_cfg["dist_thr"],
            self.post_cfg["num_nearby_joints"],
            self.post_cfg["max_detections"],
            self.post_cfg["nms_keep"],
            last.rank_scores,
        )
        return {"pred_poses": p, "pred_scores": s, "pred_valid": v, "pred_queries": q, "raw": out}

    def _eval_step(self, batch: Dict[str, Tensor], dataloader_idx: int) -> None:
        name = self.eval_sets[dataloader_idx]
        pred = self.predict_poses(batch)
        poses, gt = pred["pred_poses"], batch["poses_3d"]
        if gt.shape[-2] != poses.shape[-2]:  # 14-joint ground truth: the published 15 -> 14 mapping
            poses, _ = convert_joints(poses, PANOPTIC15, SHELF14, "panoptic15_to_shelf14_published")
        frame_ids = batch.get("frame_index")
        self.ap[dataloader_idx].update(
            poses,
            pred["pred_scores"],
            pred["pred_valid"],
            gt,
            batch["joints_vis"],
            batch["person_valid"],
            frame_ids=frame_ids,
        )
        if name in self.pcp_sets:  # PCP: the 14-joint Shelf/Campus protocol

            def to14(x: Tensor) -> Tensor:
                if x.shape[-2] == 14:
                    return x
                return convert_joints(x, PANOPTIC15, SHELF14, "panoptic15_to_shelf14_published")[0]

            self.pcp[self.pcp_sets.index(name)].update(
                to14(poses), pred["pred_valid"], to14(gt), batch["person_valid"], frame_ids=frame_ids
            )

    def _eval_epoch_end(self, stage: str) -> None:
        for i, name in enumerate(self.eval_sets):
            metrics = {f"{stage}/{name}/{k}": v for k, v in self.ap[i].compute().items()}
            if name in self.pcp_sets:
                pcp = self.pcp[self.pcp_sets.index(name)]
                metrics.update(
                    {f"{stage}/{name}/{k if k == 'pcp' else 'pcp_' + k}": v for k, v in pcp.compute().items()}
                )
                pcp.reset()
            self.ap[i].reset()
            self.log_dict({k: v.float() for k, v in metrics.items()}, sync_dist=False)

    def validation_step(self, batch: Dict[str, Tensor], batch_idx: int, dataloader_idx: int = 0) -> None:
        self._eval_step(batch, dataloader_idx)

    def test_step(self, batch: Dict[str, Tensor], batch_idx: int, dataloader_idx: int = 0) -> None:
        self._eval_step(batch, dataloader_idx)

    def on_validation_epoch_end(self) -> None:
        self._eval_epoch_end("val")

    def on_test_epoch_end(self) -> None:
        self._eval_epoch_end("test")

    # ------------------------------------------------------------------ optimisation
    def configure_optimizers(self):
        cfg = self.optim_cfg
        offsets, others = [], []
        for n, p in self.named_parameters():
            if p.requires_grad:
                (offsets if "sampling_offsets" in n or "reference_points" in n else others).append(p)
        groups = [{"params": others, "lr": cfg["lr"]}, {"params": offsets, "lr": cfg["lr"] * cfg["offset_lr_mult"]}]
        if cfg["optimizer"] == "adam":
            opt = torch.optim.Adam(groups, lr=cfg["lr"], weight_decay=cfg["weight_decay"])
        elif cfg["optimizer"] == "adamw":
            opt = torch.optim.AdamW(groups, lr=cfg["lr"], weight_decay=cfg["weight_decay"])  # 0 stays 0
        else:  # pragma: no cover - OptimOptions.check refuses it
            raise ValueError(f"optim.optimizer must be adam or adamw, got '{cfg['optimizer']}'")
        schedule = cfg["schedule"]
        if schedule == "onecycle":  # over the run's optimizer steps
            total = max(int(self.trainer.estimated_stepping_batches), 1)
            return _one_cycle(opt, [g["lr"] for g in groups], total, float(cfg["pct_start"]))
        if cfg["cosine_t_max"]:
            sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=cfg["cosine_t_max"], eta_min=1e-5)
        else:
            sched = torch.optim.lr_scheduler.MultiStepLR(opt, milestones=list(cfg["milestones"]), gamma=cfg["gamma"])
        return {"optimizer": opt, "lr_scheduler": {"scheduler": sched, "interval": "epoch"}}


class BackbonePretrainModule(L.LightningModule):
    """2D pre-training of the backbone with a heatmap loss (the decoder then trains on it frozen).

    Args:
        backbone: the PoseResNet config (a dict with ``_target_``).
        lr: Adam learning rate (the peak rate with ``schedule="onecycle"``).
        sigma: heatmap Gaussian std in heatmap pixels.
        schedule: ``constant`` or ``onecycle`` (warm-up over ``pct_start`` of ``total_steps``,
            then cosine annealing; needs ``total_steps``).
        foreground_weight: the squared error of a pixel is weighted by ``1 + foreground_weight *
            target`` (0: the plain MSE); a larger weight on the Gaussian peaks localises joints
            sooner when training from scratch.
        channels_last: train in the NHWC memory layout (faster convolutions on CPUs).
    """

    SCHEDULES = ("constant", "onecycle")

    def __init__(
        self,
        backbone: Dict[str, Any],
        lr: float = 1e-3,
        sigma: float = 2.0,
        schedule: str = "constant",
        total_steps: Optional[int] = None,
        pct_start: float = 0.1,
        foreground_weight: float = 0.0,
        channels_last: bool = False,
    ):
        super().__init__()
        if schedule not in self.SCHEDULES:
            raise ValueError(f"pretrain schedule must be one of {self.SCHEDULES}, got '{schedule}'")
        if schedule == "onecycle" and not total_steps:
            raise ValueError("pretrain schedule 'onecycle' needs total_steps (pretrain.max_steps)")
        backbone = _plain(backbone)
        self.save_hyperparameters(
            {
                "backbone": backbone,
                "lr": lr,
                "sigma": sigma,
                "schedule": schedule,
                "total_steps": total_steps,
                "pct_start": pct_start,
                "foreground_weight": foreground_weight,
                "channels_last": channels_last,
            }
        )
        self.backbone: PoseResNet = instantiate({**backbone, "frozen": False}, _convert_="all")
        self.lr, self.sigma = lr, sigma
        self.schedule, self.total_steps, self.pct_start = schedule, total_steps, pct_start
        self.foreground_weight = float(foreground_weight)
        self.channels_last = bool(channels_last)
        if self.channels_last:  # NHWC: oneDNN's faster layout on CPUs (above all with bf16)
            self.backbone.to(memory_format=torch.channels_last)

    def _loss(self, batch: Dict[str, Tensor]) -> Tensor:
        images = batch["images"].flatten(0, 1)  # (B * V, 3, H, W)
        if self.channels_last:
            images = images.contiguous(memory_format=torch.channels_last)
        _, hm = self.backbone(images, heatmaps=True)
        hm = hm.float()  # bf16 under bf16-mixed precision
        stride = images.shape[-1] / hm.shape[-1]
        joints = batch["poses_2d"].flatten(0, 1)  # (B * V, P, J, 2)
        vis = (
            batch["joints_2d_vis"].flatten(0, 1)
            & batch["person_valid"].repeat_interleave(batch["images"].shape[1], 0)[..., None]
        )
        target = gaussian_heatmaps(joints, vis, hm.shape[-2:], stride, self.sigma)
        if self.foreground_weight == 0.0:
            return F.mse_loss(hm, target) * 1000.0
        return ((hm - target) ** 2 * (1.0 + self.foreground_weight * target)).mean() * 1000.0

    def training_step(self, batch: Dict[str, Tensor], batch_idx: int) -> Tensor:
        loss = self._loss(batch)
        self.log("pretrain/loss", loss, prog_bar=True, batch_size=batch["images"].shape[0])
        return loss

    def validation_step(self, batch: Dict[str, Tensor], batch_idx: int, dataloader_idx: int = 0) -> None:
        self.log("pretrain/val_loss", self._loss(batch), batch_size=batch["images"].shape[0], add_dataloader_idx=False)

    def configure_optimizers(self):
        opt = torch.optim.Adam(self.backbone.parameters(), lr=self.lr)
        if self.schedule == "constant":
            return opt
        return _one_cycle(opt, self.lr, int(self.total_steps), self.pct_start)
