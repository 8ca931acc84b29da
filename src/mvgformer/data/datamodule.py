"""The LightningDataModule: one training set and named evaluation sets, for any data source.

Each dataset is a config with ``_target_`` (or a ready Dataset). Configs are built lazily in
:meth:`MultiViewDataModule.setup` (the Hydra node has ``_recursive_: false``), so building the
module is cheap and only the sets a stage needs are read. Before a config is instantiated:

- ``cameras`` given as a name (``CMU0``), a YAML path or a mapping is resolved through
  ``conf/cameras`` (:mod:`.arrangements`) into its camera list, and ``arrangement`` is set to
  its name when the dataset takes that argument and the config does not set it; a list of
  cameras is checked too (at least 2 distinct cameras). This works for every dataset class
  with a ``cameras`` argument: the synthetic on-the-fly dataset and the readers alike.
- every entry of ``shared`` (e.g. ``root``, ``input_size``) and ``skip_missing`` is passed to
  each dataset whose class takes that argument and whose config does not set it.

Evaluation sets keep their config order: ``val_dataloader()`` / ``test_dataloader()`` return one
DataLoader per set in that order, and :attr:`eval_set_names` gives the names (the metric
prefixes ``val/<name>/ap25``). Batches are collated with person padding (:mod:`.collate`). A
set whose frames differ in their number of views (it has ``view_counts()``, e.g.
:class:`~mvgformer.data.AnyRigDataset`) is served in batches of one count
(:class:`~.grouped_batches.ViewCountBatchSampler`), for training and evaluation alike, each
process taking its own share of the batches.

**Validation apart from test.** ``val_sets`` maps an evaluation set's name to overrides of its
config for validation (``{CMU0: {seed: 2000}}``: the same rig and arrangement, other frames), so
model selection never sees the test frames. A set without an entry validates on its test
frames: the published protocol of the real datasets, which select on the test sequences; the
module logs which sets do (:attr:`validated_on_test`).
"""

from __future__ import annotations

import inspect
import os
from typing import Any, Dict, List, Mapping, Optional, Union

import lightning as L
import torch
from hydra.utils import get_object, instantiate
from omegaconf import DictConfig, ListConfig, OmegaConf
from torch.utils.data import DataLoader, Dataset

from .arrangements import load_arrangement
from .collate import PadCollate
from .grouped_batches import ViewCountBatchSampler

DatasetSpec = Union[Dataset, Mapping[str, Any], DictConfig]


def default_num_workers() -> int:
    """0 on a CPU-only machine (loading in the main process), else min(8, CPU count)."""
    if not torch.cuda.is_available():
        return 0
    return min(8, os.cpu_count() or 1)


def _accepts(target: Any, name: str) -> bool:
    """Whether ``target(...)`` takes a keyword argument ``name``."""
    try:
        params = inspect.signature(target).parameters
    except (TypeError, ValueError):
        return False
    return name in params or any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())


def _plain(node: Any) -> Any:
    if isinstance(node, (DictConfig, ListConfig)):
        return OmegaConf.to_container(node, resolve=True, throw_on_missing=True)
    return node


def build_dataset(spec: DatasetSpec, shared: Optional[Mapping[str, Any]] = None, where: str = "dataset") -> Dataset:
    """Instantiate one dataset config (see the module docstring); a Dataset is returned as is."""
    if isinstance(spec, Dataset):
        return spec
    spec = _plain(spec)
    if not isinstance(spec, Mapping) or "_target_" not in spec:
        raise ValueError(f"{where}: a dataset config is a mapping with '_target_', got {spec!r}")
    spec = dict(spec)
    target = get_object(str(spec["_target_"]))
    cameras = spec.get("cameras")
    if cameras is not None:
        arrangement = load_arrangement(cameras)  # validates: >= 2 distinct cameras
        spec["cameras"] = list(arrangement.cameras)
        if (
            not isinstance(cameras, (list, tuple))
            and spec.get("arrangement") is None
            and _accepts(target, "arrangement")
        ):
            spec["arrangement"] = arrangement.name
    for key, value in (shared or {}).items():
        if key not in spec and _accepts(target, key):
            spec[key] = value
    args = spec.pop("_args_", [])
    kwargs = {k: v for k, v in spec.items() if k not in ("_target_", "_recursive_", "_convert_", "_partial_")}
    # nested configs with _target_ are built by Hydra; the dataset itself is called directly so its
    # errors (FileNotFoundError, DatasetError, ...) reach the caller unwrapped
    kwargs = instantiate(kwargs, _convert_="all") if kwargs else {}
    return target(*args, **kwargs)


class MultiViewDataModule(L.LightningDataModule):
    """Training and evaluation data of the data contract.

    Args:
        train: the training dataset config (or Dataset); None for evaluation only.
        eval_sets: name -> dataset config (or Dataset), in dataloader order.
        batch_size, eval_batch_size: per-process batch sizes.
        num_workers: DataLoader workers; None: :func:`default_num_workers` (0 on CPU).
        skip_missing: passed to every dataset that takes it (readers: skip frames with missing images).
        shared: arguments passed to every dataset that takes them and does not set them.
        max_people: pad persons to this fixed number (None: the largest in each batch).
        val_sets: name -> overrides of that evaluation set's config for validation (another
            seed); names not in ``eval_sets`` are an error; sets left out validate on their test
            frames.
        shuffle: shuffle the training set (a set whose view count varies per frame: within each
            count and the batch order, from the epoch and the seed). pin_memory: None pins when
            CUDA is available.
        drop_last: drop the last incomplete training batch (of each view count, for such a set).
    """

    def __init__(
        self,
        train: Optional[DatasetSpec] = None,
        eval_sets: Optional[Mapping[str, DatasetSpec]] = None,
        batch_size: int = 1,
        eval_batch_size: int = 1,
        num_workers: Optional[int] = None,
        skip_missing: bool = False,
        shared: Optional[Mapping[str, Any]] = None,
        max_people: Optional[int] = None,
        val_sets: Optional[Mapping[str, Mapping[str, Any]]] = None,
        shuffle: bool = True,
        pin_memory: Optional[bool] = None,
        drop_last: bool = False,
    ) -> None:
        super().__init__()
        self.train_spec = train
        self.eval_specs: Dict[str, DatasetSpec] = {str(k): v for k, v in (eval_sets or {}).items()}
        for name in self.eval_specs:
            if not name or "/" in name:
                raise ValueError(
                    f"evaluation set name '{name}' must be non-empty and without '/' (it prefixes metrics)"
                )
        if int(batch_size) < 1 or int(eval_batch_size) < 1:
            raise ValueError(f"batch sizes must be >= 1, got {batch_size} and {eval_batch_size}")
        self.batch_size, self.eval_batch_size = int(batch_size), int(eval_batch_size)
        self.num_workers = default_num_workers() if num_workers is None else int(num_workers)
        self.skip_missing = bool(skip_missing)
        self.shared = dict(_plain(shared) or {})
        self.shared.setdefault("skip_missing", self.skip_missing)
        self.max_people = None if max_people is None else int(max_people)
        self.shuffle, self.drop_last = bool(shuffle), bool(drop_last)
        self.pin_memory = torch.cuda.is_available() if pin_memory is None else bool(pin_memory)
        self.val_overrides: Dict[str, Dict[str, Any]] = {
            str(k): dict(_plain(v) or {}) for k, v in (val_sets or {}).items()
        }
        unknown = sorted(set(self.val_overrides) - set(self.eval_specs))
        if unknown:
            raise ValueError(f"val_sets: {unknown} are not evaluation sets (eval_sets: {sorted(self.eval_specs)})")
        self.train_set: Optional[Dataset] = None
        self.eval_datasets: Dict[str, Dataset] = {}
        self.val_datasets: Dict[str, Dataset] = {}

    @property
    def eval_set_names(self) -> List[str]:
        """Names of the evaluation sets, in dataloader order."""
        return list(self.eval_specs)

    def setup(self, stage: Optional[str] = None) -> None:
        """Build the datasets a stage needs (once)."""
        if stage in (None, "fit") and self.train_set is None and self.train_spec is not None:
            self.train_set = build_dataset(self.train_spec, self.shared, "data.train")
        if stage in (None, "fit", "validate"):
            for name, spec in self.eval_specs.items():
                if name in self.val_datasets:
                    continue
                if name in self.val_overrides:
                    merged = {**dict(_plain(spec)), **self.val_overrides[name]}
                    self.val_datasets[name] = build_dataset(merged, self.shared, f"data.val_sets.{name}")
                else:
                    self.val_datasets[name] = self._eval_dataset(name)
        if stage in (None, "fit", "validate", "test", "predict"):
            for name in self.eval_specs:
                self._eval_dataset(name)

    def _eval_dataset(self, name: str) -> Dataset:
        if name not in self.eval_datasets:
            self.eval_datasets[name] = build_dataset(self.eval_specs[name], self.shared, f"data.eval_sets.{name}")
        return self.eval_datasets[name]

    @property
    def validated_on_test(self) -> List[str]:
        """The evaluation sets whose validation uses their test frames (no ``val_sets`` entry)."""
        return [n for n in self.eval_specs if n not in self.val_overrides]

    def _loader(self, dataset: Dataset, batch_size: int, shuffle: bool, drop_last: bool = False) -> DataLoader:
        counts = getattr(dataset, "view_counts", None)
        if callable(counts):  # views vary per frame: batches of one count, this process's share
            trainer = getattr(self, "trainer", None)
            batches = ViewCountBatchSampler(
                batch_size=batch_size,
                drop_last=drop_last,
                view_counts=counts(),
                shuffle=shuffle,
                seed=int(os.environ.get("PL_GLOBAL_SEED", 0)),  # the run's seed (seed_everything)
                num_replicas=int(getattr(trainer, "world_size", 1) or 1) if trainer is not None else 1,
                rank=int(getattr(trainer, "global_rank", 0) or 0) if trainer is not None else 0,
            )
            loader_args: Dict[str, Any] = {"batch_sampler": batches}
        else:
            loader_args = {"batch_size": batch_size, "shuffle": shuffle, "drop_last": drop_last}
        return DataLoader(
            dataset,
            **loader_args,
            num_workers=self.num_workers,
            collate_fn=PadCollate(self.max_people),
            pin_memory=self.pin_memory,
            persistent_workers=self.num_workers > 0,
        )

    def train_dataloader(self) -> DataLoader:
        if self.train_set is None:
            if self.train_spec is None:
                raise RuntimeError("MultiViewDataModule: no training set configured (data.train)")
            self.setup("fit")
        return self._loader(self.train_set, self.batch_size, self.shuffle, self.drop_last)

    def eval_dataloaders(self) -> List[DataLoader]:
        """One DataLoader per evaluation set, in :attr:`eval_set_names` order."""
        if len(self.eval_datasets) < len(self.eval_specs):
            self.setup("validate")
        return [self._loader(self.eval_datasets[n], self.eval_batch_size, False) for n in self.eval_set_names]

    def val_dataloader(self) -> List[DataLoader]:
        """One DataLoader per evaluation set, in order, over its validation frames."""
        if len(self.val_datasets) < len(self.eval_specs):
            self.setup("validate")
        return [self._loader(self.val_datasets[n], self.eval_batch_size, False) for n in self.eval_set_names]

    def test_dataloader(self) -> List[DataLoader]:
        return self.eval_dataloaders()
