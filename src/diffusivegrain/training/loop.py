"""Training loop shared by f_e and f_r: device detection, optional DDP + AMP, resume, logging.

Single CPU process by default. Under ``torchrun --nproc_per_node=N`` (WORLD_SIZE > 1) it joins a
process group (NCCL on CUDA, Gloo otherwise), wraps the predictor in DDP and shards the data with a
DistributedSampler; AMP (fp16 autocast + GradScaler) switches on only on CUDA. Rank 0 alone logs
and writes checkpoints.

Optional: a warm-up + cosine learning-rate schedule (``lr_schedule: cosine``) and an exponential
moving average of the weights (``ema_decay``). With EMA on, validation, figures and ``model.pt``
use the averaged weights; epoch checkpoints keep both, so resume is exact.

Determinism: the global RNG is reseeded from (seed, epoch, rank) at each epoch start and the
shuffle order from (seed, epoch), so a run resumed from ``epoch_k.pt`` continues exactly as the
uninterrupted run would (bit-identical on CPU).
"""
from __future__ import annotations

import copy
import math
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable

import torch
import torch.distributed as dist
from torch.utils.data import DataLoader, Dataset, DistributedSampler

from ..predictors.base import Predictor
from ..predictors.device import detect_device
from ..predictors.model_file import CheckpointConfigError, load_checkpoint, load_state_into, save_checkpoint
from .checkpoints import check_resume, epoch_path, latest_checkpoint, prune_checkpoints


@dataclass
class DistInfo:
    rank: int = 0
    world_size: int = 1
    local_rank: int = 0
    device: torch.device = torch.device("cpu")

    @property
    def enabled(self) -> bool:
        return self.world_size > 1

    @property
    def is_main(self) -> bool:
        return self.rank == 0


def setup_distributed(prefer_device: str | None = None) -> DistInfo:
    """Join the torchrun process group when WORLD_SIZE > 1; otherwise a single process."""
    world = int(os.environ.get("WORLD_SIZE", 1))
    if world <= 1:
        return DistInfo(device=detect_device(prefer_device))
    rank, local = int(os.environ["RANK"]), int(os.environ.get("LOCAL_RANK", 0))
    if torch.cuda.is_available():
        torch.cuda.set_device(local)
        device = torch.device("cuda", local)
        backend = "nccl"
    else:
        device, backend = torch.device("cpu"), "gloo"
    if not dist.is_initialized():
        dist.init_process_group(backend=backend)
    return DistInfo(rank, world, local, device)


@dataclass
class TrainConfig:
    epochs: int = 10
    batch_size: int = 1
    lr: float = 1e-5
    weight_decay: float = 1e-5
    grad_clip: float | None = 1.0
    num_workers: int = 0
    seed: int = 0
    amp: bool = True  # CUDA only; ignored on CPU
    checkpoint_every: int = 1
    keep_last: int = 2  # epoch checkpoints kept for resume
    max_train_batches: int | None = None  # cap per epoch (smoke runs)
    max_val_batches: int | None = None
    device: str | None = None  # None: detect
    # Mirror a random half of each batch left-right (tank x -> -x): state, action and target
    # together. Valid because the incline runs along the image rows (y) and the action image is
    # drawn geometrically, so a mirrored sample is another physically possible sample.
    hflip: bool = False
    num_threads: int | None = None  # torch intra-op threads (CPU); None: torch's default
    lr_schedule: str = "constant"  # constant | cosine (linear warm-up, then cosine to lr_min_ratio * lr)
    warmup_steps: int = 0
    lr_min_ratio: float = 0.0
    ema_decay: float | None = None  # e.g. 0.999; None: no weight averaging

    def __post_init__(self) -> None:
        if self.lr_schedule not in ("constant", "cosine"):
            raise ValueError(f"TrainConfig.lr_schedule must be 'constant' or 'cosine', got {self.lr_schedule!r}")
        if self.ema_decay is not None and not 0.0 < self.ema_decay < 1.0:
            raise ValueError(f"TrainConfig.ema_decay must be in (0, 1), got {self.ema_decay}")

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "TrainConfig":
        unknown = set(d) - set(cls.__dataclass_fields__)
        if unknown:
            raise ValueError(f"TrainConfig: unknown field(s) {sorted(unknown)}")
        return cls(**d)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


# Called on rank 0 after each epoch: (predictor, epoch, is_last) -> extra metrics to log.
EpochHook = Callable[[Predictor, int, bool], dict[str, float]]


def _to(batch: dict, device: torch.device) -> dict:
    return {k: (v.to(device, non_blocking=True) if torch.is_tensor(v) else v) for k, v in batch.items()}


_FLIP_KEYS = ("state", "action", "target")


def _hflip(batch: dict) -> dict:
    """Mirror a random half of the batch along the image columns (uses the global RNG)."""
    m = torch.rand(batch["state"].shape[0], device=batch["state"].device) < 0.5
    if not bool(m.any()):
        return batch
    out = dict(batch)
    for k in _FLIP_KEYS:
        if k in out and torch.is_tensor(out[k]) and out[k].ndim == 4:
            v = out[k]
            out[k] = torch.where(m.view(-1, 1, 1, 1), v.flip(-1), v)
    return out


def lr_factor(cfg: TrainConfig, step: int, total_steps: int) -> float:
    """Multiplier on cfg.lr at optimiser step ``step`` (0-based) of ``total_steps``."""
    if cfg.warmup_steps and step < cfg.warmup_steps:
        return (step + 1) / cfg.warmup_steps
    if cfg.lr_schedule == "constant":
        return 1.0
    span = max(total_steps - cfg.warmup_steps, 1)
    prog = min(max(step - cfg.warmup_steps, 0) / span, 1.0)
    return cfg.lr_min_ratio + (1.0 - cfg.lr_min_ratio) * 0.5 * (1.0 + math.cos(math.pi * prog))


class WeightEMA:
    """Exponential moving average of a predictor's parameters and buffers (a deep copy)."""

    def __init__(self, predictor: Predictor, decay: float):
        self.decay = float(decay)
        self.model: Predictor = copy.deepcopy(predictor).eval()
        for p in self.model.parameters():
            p.requires_grad_(False)

    @torch.no_grad()
    def update(self, predictor: Predictor) -> None:
        src = predictor.state_dict()
        for k, v in self.model.state_dict().items():
            if v.dtype.is_floating_point:
                v.mul_(self.decay).add_(src[k].detach(), alpha=1.0 - self.decay)
            else:
                v.copy_(src[k])


def _mean_loss(model, loader, device, amp: bool, max_batches: int | None, dist_info: DistInfo) -> float:
    total, n = torch.zeros((), device=device, dtype=torch.float64), torch.zeros((), device=device, dtype=torch.float64)
    for i, batch in enumerate(loader):
        if max_batches is not None and i >= max_batches:
            break
        batch = _to(batch, device)
        with torch.autocast(device_type=device.type, dtype=torch.float16, enabled=amp):
            loss = model(batch)
        bs = batch["state"].shape[0]
        total += loss.detach().double() * bs
        n += bs
    if dist_info.enabled:
        dist.all_reduce(total)
        dist.all_reduce(n)
    return float(total / n.clamp_min(1))


TIMING_SUFFIXES = ("_s", "_per_s")  # run-specific: machine speed, never stored in hashed outputs


def without_timings(record: dict[str, float]) -> dict[str, float]:
    """A metrics record without its timings, so identical training gives identical files."""
    return {k: v for k, v in record.items() if not k.endswith(TIMING_SUFFIXES)}


def progress_line(rec: dict[str, float], epochs: int, seconds: float) -> str:
    """One console line per epoch: losses, the validation metrics and the epoch's time."""
    parts = [f"epoch {int(rec['epoch'])}/{epochs}"]
    parts += [f"{k} {v:.4g}" for k, v in without_timings(rec).items() if k not in ("epoch", "lr")]
    return "  ".join(parts + [f"{seconds:.0f} s"])


def fit(
    predictor: Predictor,
    train_ds: Dataset,
    val_ds: Dataset | None,
    run_dir: str | os.PathLike,
    dataset_hash: str,
    cfg: TrainConfig,
    logger: Any | None = None,
    epoch_hook: EpochHook | None = None,
    stop_after_epochs: int | None = None,
    dist_info: DistInfo | None = None,
) -> list[dict[str, float]]:
    """Train ``predictor`` for ``cfg.epochs`` epochs, resuming from the latest checkpoint in run_dir.

    ``logger``: the ``mlflow`` module (or anything with log_metrics(dict, step=)), rank 0 only.
    ``stop_after_epochs``: return after that many epochs of this call (simulates an interruption).
    Returns the per-epoch history; writes ``run_dir/epoch_XXXX.pt`` and finally ``run_dir/model.pt``.
    """
    di = dist_info or setup_distributed(cfg.device)
    device = di.device
    run_dir = Path(run_dir)
    use_amp = bool(cfg.amp and device.type == "cuda")
    if cfg.num_threads:
        torch.set_num_threads(int(cfg.num_threads))
    predictor.to(device)
    opt = torch.optim.AdamW(predictor.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    scaler = torch.amp.GradScaler("cuda", enabled=use_amp)
    ema = WeightEMA(predictor, cfg.ema_decay) if cfg.ema_decay else None
    history: list[dict[str, float]] = []
    start = 0

    latest = latest_checkpoint(run_dir)
    if latest is not None:  # resume
        ck = load_checkpoint(latest, "cpu")
        check_resume(ck, predictor, dataset_hash, latest)
        load_state_into(predictor, ck["model"], latest)
        predictor.to(device)
        if "optimizer" in ck:
            opt.load_state_dict(ck["optimizer"])
        if "scaler" in ck and use_amp:
            scaler.load_state_dict(ck["scaler"])
        if ema is not None:
            if "ema" not in ck:
                raise CheckpointConfigError(latest, "ema", "absent", f"ema_decay={cfg.ema_decay}")
            load_state_into(ema.model, ck["ema"], latest)
            ema.model.to(device)
        start, history = int(ck["epoch"]), list(ck.get("history", []))
        if logger is not None and di.is_main:
            logger.set_tag("resumed_from", str(latest))
            for h in history:  # so the resumed run shows the whole curve
                logger.log_metrics({k: v for k, v in h.items() if k != "epoch"}, step=int(h["epoch"]))

    model: torch.nn.Module = predictor
    if di.enabled:
        model = torch.nn.parallel.DistributedDataParallel(
            predictor, device_ids=[device.index] if device.type == "cuda" else None)

    sampler = DistributedSampler(train_ds, di.world_size, di.rank, shuffle=True, seed=cfg.seed) if di.enabled else None
    val_loader = None
    if val_ds is not None and len(val_ds) > 0:
        vs = DistributedSampler(val_ds, di.world_size, di.rank, shuffle=False) if di.enabled else None
        val_loader = DataLoader(val_ds, batch_size=cfg.batch_size, shuffle=False, sampler=vs, num_workers=cfg.num_workers)

    per_epoch = math.ceil(len(train_ds) / (cfg.batch_size * di.world_size))
    if cfg.max_train_batches is not None:
        per_epoch = min(per_epoch, cfg.max_train_batches)
    total_steps = per_epoch * cfg.epochs
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda k: lr_factor(cfg, k, total_steps))
    if latest is not None and "lr_scheduler" in ck:
        sched.load_state_dict(ck["lr_scheduler"])
        for g, base in zip(opt.param_groups, sched.base_lrs):  # LambdaLR's constructor reset it
            g["lr"] = base * lr_factor(cfg, sched.last_epoch, total_steps)
    evaluated = ema.model if ema is not None else predictor

    done_here = 0
    for epoch in range(start, cfg.epochs):
        torch.manual_seed(cfg.seed * 1_000_003 + epoch * 7919 + di.rank)
        if sampler is not None:
            sampler.set_epoch(epoch)
            loader = DataLoader(train_ds, batch_size=cfg.batch_size, sampler=sampler, num_workers=cfg.num_workers,
                                drop_last=False, pin_memory=device.type == "cuda")
        else:
            g = torch.Generator().manual_seed(cfg.seed * 1_000_003 + epoch)
            loader = DataLoader(train_ds, batch_size=cfg.batch_size, shuffle=True, generator=g,
                                num_workers=cfg.num_workers, drop_last=False)
        model.train()
        t0, tot, n = time.perf_counter(), 0.0, 0
        for i, batch in enumerate(loader):
            if cfg.max_train_batches is not None and i >= cfg.max_train_batches:
                break
            batch = _to(batch, device)
            if cfg.hflip:
                batch = _hflip(batch)
            with torch.autocast(device_type=device.type, dtype=torch.float16, enabled=use_amp):
                loss = model(batch)
            if not torch.isfinite(loss):
                raise FloatingPointError(f"epoch {epoch} batch {i}: loss is {loss.item()}")
            opt.zero_grad(set_to_none=True)
            scaler.scale(loss).backward()
            if cfg.grad_clip:
                scaler.unscale_(opt)
                torch.nn.utils.clip_grad_norm_(predictor.parameters(), cfg.grad_clip)
            scaler.step(opt)
            scaler.update()
            sched.step()
            if ema is not None:
                ema.update(predictor)
            bs = batch["state"].shape[0]
            tot, n = tot + loss.item() * bs, n + bs
        dt = time.perf_counter() - t0
        rec: dict[str, float] = {"epoch": epoch + 1, "train_loss": tot / max(n, 1),
                                 "train_samples_per_s": n * di.world_size / max(dt, 1e-9),
                                 "lr": float(opt.param_groups[0]["lr"])}
        if val_loader is not None:
            val_model = ema.model if ema is not None else model
            val_model.eval()
            with torch.no_grad(), torch.random.fork_rng(devices=[]):
                torch.manual_seed(cfg.seed + 12_345)  # same diffusion noise every epoch
                rec["val_loss"] = _mean_loss(val_model, val_loader, device, use_amp, cfg.max_val_batches, di)
        is_last = epoch + 1 == cfg.epochs
        if di.is_main:
            if epoch_hook is not None:
                evaluated.eval()
                with torch.random.fork_rng(devices=[]):
                    rec.update(epoch_hook(evaluated, epoch + 1, is_last))
            if logger is not None:  # timings go to MLflow and the console, never into saved files
                logger.log_metrics({k: float(v) for k, v in rec.items() if k != "epoch"}, step=epoch + 1)
            print(progress_line(rec, cfg.epochs, time.perf_counter() - t0), flush=True)
            history.append(without_timings(rec))
            if (epoch + 1) % cfg.checkpoint_every == 0 or is_last:
                extra = {"ema": {k: v.detach().cpu() for k, v in ema.model.state_dict().items()}} if ema else {}
                save_checkpoint(epoch_path(run_dir, epoch + 1), predictor, dataset_hash, epoch + 1,
                                optimizer=opt.state_dict(), scaler=scaler.state_dict(),
                                lr_scheduler=sched.state_dict(), train_config=cfg.to_dict(), history=history,
                                **extra)
                prune_checkpoints(run_dir, cfg.keep_last)
        if di.enabled:
            dist.barrier()
        done_here += 1
        if stop_after_epochs is not None and done_here >= stop_after_epochs and not is_last:
            return history
    if ema is not None:  # the trained predictor is the averaged one
        predictor.load_state_dict(ema.model.state_dict())
    if di.is_main:
        save_checkpoint(run_dir / "model.pt", predictor, dataset_hash, cfg.epochs,
                        train_config=cfg.to_dict(), history=history)
    return history
