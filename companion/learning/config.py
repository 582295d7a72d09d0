"""Training configuration: frozen dataclasses loaded once from ``configs/skelunet.toml``."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from companion.config_toml import load_toml_dataclass
from companion.errors import InputError
from companion.skeleton.arch import get_arch

__all__ = [
    "DatasetConfig",
    "TrainConfig",
    "GridSearchConfig",
    "SkelUnetConfig",
    "load_config",
    "LOSSES",
    "OPTIMIZERS",
]

LOSSES = ("mse", "bce", "ws", "f1")  # the paper's three, then a soft F1 over the batch
OPTIMIZERS = ("adam", "sgd")
DEVICES = ("auto", "cpu", "cuda")


@dataclass(frozen=True)
class DatasetConfig:
    """Where the dataset lives and how it was made (``dataset make``)."""

    dir_path: str
    seed: int
    count: int

    def __post_init__(self) -> None:
        if self.count < 2:
            raise InputError(f"dataset.count must be >= 2, got {self.count}")


@dataclass(frozen=True)
class TrainConfig:
    """One training run. ``loss``: mse | bce | ws (the paper's three) | f1 (soft F1 of the batch, for
    fine-tuning); ``pos_weight`` scales the BCE term of skeleton cells (1.0 = plain BCE); ``ws_c1`` the WS
    constant. The learning rate follows a cosine from ``lr`` to ``lr_final`` over ``epochs``
    (``lr_final == lr``: constant, as in the paper).

    Optional: ``init_from``, a checkpoint whose weights start a new run (fresh optimizer and schedule);
    ``teacher``, an exported SkelUnet ONNX graph whose probabilities are mixed into the targets
    (knowledge distillation): target = (1 − ``teacher_weight``)·Zhang-Suen + ``teacher_weight``·teacher."""

    arch: str
    seed: int
    loss: str
    pos_weight: float
    ws_c1: float
    optimizer: str
    lr: float
    lr_final: float
    momentum: float
    epochs: int
    batch_size: int
    threads: int
    device: str
    out_dir: str
    eval_every_epochs: int
    max_wall_s: float
    init_from: str = ""
    teacher: str = ""
    teacher_weight: float = 0.5

    def __post_init__(self) -> None:
        if not 0.0 <= self.teacher_weight <= 1.0:
            raise InputError(f"train.teacher_weight must lie in [0, 1], got {self.teacher_weight}")
        for name in ("init_from", "teacher"):
            path = getattr(self, name)
            if path and not Path(path).is_file():
                raise InputError(f"train.{name}: no such file {path}")
        if self.loss not in LOSSES:
            raise InputError(f"train.loss must be one of {LOSSES}, got {self.loss!r}")
        if self.optimizer not in OPTIMIZERS:
            raise InputError(f"train.optimizer must be one of {OPTIMIZERS}, got {self.optimizer!r}")
        if self.device not in DEVICES:
            raise InputError(f"train.device must be one of {DEVICES}, got {self.device!r}")
        if not 0.0 < self.ws_c1 < 1.0:
            raise InputError(f"train.ws_c1 must lie in (0, 1), got {self.ws_c1}")
        if self.pos_weight <= 0.0:
            raise InputError(f"train.pos_weight must be > 0, got {self.pos_weight}")
        if not 0.0 < self.lr_final <= self.lr:
            raise InputError(f"need 0 < train.lr_final <= train.lr, got {self.lr_final}, {self.lr}")
        if not 0.0 <= self.momentum < 1.0:
            raise InputError(f"train.momentum must lie in [0, 1), got {self.momentum}")
        for name in ("epochs", "batch_size", "threads", "eval_every_epochs"):
            if int(getattr(self, name)) < 1:
                raise InputError(f"train.{name} must be >= 1, got {getattr(self, name)}")
        if self.max_wall_s < 0:
            raise InputError(f"train.max_wall_s must be >= 0 (0 = no limit), got {self.max_wall_s}")
        get_arch(self.arch)


@dataclass(frozen=True)
class GridSearchConfig:
    """The paper's grid: every loss × optimizer × learning rate, ``epochs`` each, constant lr."""

    losses: tuple[str, ...]
    optimizers: tuple[str, ...]
    lrs: tuple[float, ...]
    epochs: int
    out_dir: str

    def __post_init__(self) -> None:
        bad = [x for x in self.losses if x not in LOSSES] + [
            x for x in self.optimizers if x not in OPTIMIZERS
        ]
        if bad:
            raise InputError(f"grid_search: unknown losses/optimizers {bad}")
        if not self.lrs or any(lr <= 0 for lr in self.lrs):
            raise InputError(f"grid_search.lrs must be positive, got {self.lrs}")
        if self.epochs < 1:
            raise InputError(f"grid_search.epochs must be >= 1, got {self.epochs}")


@dataclass(frozen=True)
class SkelUnetConfig:
    dataset: DatasetConfig
    train: TrainConfig
    grid_search: GridSearchConfig

    def with_train(self, **changes: Any) -> SkelUnetConfig:
        return replace(self, train=replace(self.train, **changes))


def load_config(path: Path) -> SkelUnetConfig:
    """Parse and validate a SkelUnet TOML (see ``configs/skelunet.toml``): every section and key checked,
    unknown ones refused (:mod:`companion.config_toml`)."""
    return load_toml_dataclass(SkelUnetConfig, path)
