"""Training: initial-pose VAE pre-training, then the joint training of Eq. 5; checkpoints and exact resume.

``train(data_dir, run_dir, ...)`` is the library entry point; ``choreo train`` and
``torchrun --nproc-per-node N -m choreo.cli train DATA -o RUN_DIR`` call it. Under torchrun the model is
wrapped in DistributedDataParallel (gloo on CPU, nccl on GPU); every rank draws its own windows (its
random stream is seeded by (seed, step, rank): a disjoint random shard of the window population, like a
DistributedSampler over an infinite shuffled window list); only rank 0 writes logs and checkpoints.

Determinism: the windows, augmentation, dropout and scheduled-sampling draws of step s depend only on
(seed, s, rank), and the checkpoint stores the optimiser state, so a resumed run computes the same losses
as an uninterrupted one.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import time
from dataclasses import asdict
from pathlib import Path
from typing import Callable, Optional

import numpy as np
import torch

from ...data import TrainingData
from ...errors import ChoreoError, DataError, ModelError, OutputError
from ...io_utils import atomic_path
from ..base import save_generator
from .config import ModelConfig, TrainConfig
from .model import GenDance

CHECKPOINT_VERSION = 2  # 2: the model inside is a format-2 generator payload (choreo.generators.base)
CHECKPOINT = "checkpoint.pt"
FINAL_MODEL = "model.pt"
LOG_FILE = "train.log"
METRICS_FILE = "metrics.jsonl"


# ----------------------------------------------------------------------------------------- schedules
def learning_rate(step: int, total: int, config: TrainConfig) -> float:
    """Linear warmup, then cosine decay from lr to lr_min."""
    if step < config.warmup_steps:
        return config.lr * (step + 1) / config.warmup_steps
    progress = (step - config.warmup_steps) / max(1, total - config.warmup_steps)
    return config.lr_min + 0.5 * (config.lr - config.lr_min) * (1 + math.cos(math.pi * min(1.0, progress)))


def teacher_forcing(step: int, total: int, config: TrainConfig) -> float:
    """Scheduled sampling: p(true previous pose) decays linearly to 0 at teacher_forcing_end_frac."""
    end = config.teacher_forcing_end_frac * total
    if end <= 0:
        return 0.0
    return config.teacher_forcing_start * max(0.0, 1.0 - step / end)


def _step_seed(seed: int, step: int, rank: int, salt: int = 0) -> int:
    return int(np.random.SeedSequence([seed, step, rank, salt]).generate_state(1, np.uint64)[0] % (2**63 - 1))


def to_tensors(batch: dict[str, np.ndarray], device) -> dict[str, torch.Tensor]:
    return {k: torch.from_numpy(v).to(device) for k, v in batch.items()}


# ------------------------------------------------------------------------------------ distributed
class Dist:
    """torchrun's environment: rank, world size, device; initialises the process group when needed."""

    def __init__(self):
        self.world = int(os.environ.get("WORLD_SIZE", "1"))
        self.rank = int(os.environ.get("RANK", "0"))
        self.local_rank = int(os.environ.get("LOCAL_RANK", "0"))
        self.enabled = self.world > 1
        if torch.cuda.is_available():
            self.device = torch.device("cuda", self.local_rank)
            torch.cuda.set_device(self.device)
        else:
            self.device = torch.device("cpu")
        if self.enabled and not torch.distributed.is_initialized():
            backend = "nccl" if self.device.type == "cuda" else "gloo"
            torch.distributed.init_process_group(backend=backend)

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    def barrier(self):
        if self.enabled:
            torch.distributed.barrier()

    def close(self):
        if self.enabled and torch.distributed.is_initialized():
            torch.distributed.destroy_process_group()


# ------------------------------------------------------------------------------------ checkpoints
def _configs_differ(a: dict, b: dict) -> list[str]:
    return sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))


def save_checkpoint(path: Path, model: GenDance, optimizer, state: dict) -> None:
    payload = model.payload({})
    payload.update(
        checkpoint_version=CHECKPOINT_VERSION,
        train_config=state["train_config"],
        optimizer=optimizer.state_dict(),
        train_state={k: v for k, v in state.items() if k != "train_config"},
        rng={"torch": torch.get_rng_state(), "numpy": json.dumps(np.random.get_state()[1].tolist())},
    )
    with atomic_path(path, force=True) as tmp:
        torch.save(payload, tmp)


def load_checkpoint(path: Path) -> dict:
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001
        raise ModelError(f"{path}: corrupt checkpoint ({type(exc).__name__}); delete it to start over") from None
    if not isinstance(payload, dict) or payload.get("checkpoint_version") != CHECKPOINT_VERSION:
        raise ModelError(f"{path}: not a choreo training checkpoint of version {CHECKPOINT_VERSION}")
    return payload


# ---------------------------------------------------------------------------------------- logging
class RunLog:
    """Human log (train.log) and one JSON line per logged step (metrics.jsonl), rank 0 only."""

    def __init__(self, run_dir: Path, enabled: bool):
        self.enabled = enabled
        self.run_dir = run_dir

    def line(self, text: str) -> None:
        if self.enabled:
            with open(self.run_dir / LOG_FILE, "a") as f:
                f.write(time.strftime("%Y-%m-%d %H:%M:%S ") + text + "\n")

    def metrics(self, record: dict) -> None:
        if self.enabled:
            with open(self.run_dir / METRICS_FILE, "a") as f:
                f.write(json.dumps(record) + "\n")


# ------------------------------------------------------------------------------------------- train
def all_train_poses(data: TrainingData) -> np.ndarray:
    """Every train-split pose of every view (N, 42): the initial-pose VAE's training set."""
    return np.concatenate([v[: c.train_end] for c in data.clips for v in c.poses.values()])


def pretrain_vae(model: GenDance, poses: np.ndarray, config: TrainConfig, seed: int, on_step=None) -> dict:
    """Fit the initial-pose VAE on single poses (N, 42) model space (Eq. 3). Returns the last losses."""
    vae = model.pose_vae
    optimizer = torch.optim.Adam(vae.parameters(), lr=config.vae_lr)
    rng = np.random.default_rng([seed, 1])
    generator = torch.Generator().manual_seed(seed)
    poses_t = torch.from_numpy(poses).to(model.device)
    losses = {}
    for step in range(config.vae_steps):
        for group in optimizer.param_groups:  # cosine to 5 %
            group["lr"] = config.vae_lr * (0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * step / max(1, config.vae_steps))))
        index = torch.from_numpy(rng.integers(0, len(poses), size=config.vae_batch))
        losses = model.vae_loss(poses_t[index], generator)
        optimizer.zero_grad(set_to_none=True)
        losses["vae"].backward()
        optimizer.step()
        if on_step is not None:
            on_step(step, {k: v.item() for k, v in losses.items()})
    return {k: v.item() for k, v in losses.items()}


@torch.no_grad()
def held_out_loss(model: GenDance, batch: dict[str, torch.Tensor], use_contrastive: bool) -> dict[str, float]:
    was_training = model.training
    model.eval()
    try:
        losses = model(batch, teacher_forcing=0.0, use_contrastive=use_contrastive)
    finally:
        model.train(was_training)
    return {k: float(v) for k, v in losses.items()}


def train(
    data_dir: str | Path,
    run_dir: str | Path,
    model_config: ModelConfig | None = None,
    train_config: TrainConfig | None = None,
    seed: int = 0,
    resume: bool = False,
    steps: Optional[int] = None,
    epochs: Optional[float] = None,
    cache_dir: str | Path | None = None,
    stop_at_step: Optional[int] = None,
    on_event: Optional[Callable[[str, dict], None]] = None,
) -> dict:
    """Train GenDance on a training directory; write RUN_DIR/{checkpoint.pt, model.pt, train.log, metrics.jsonl}.

    ``steps`` / ``epochs`` override ``train_config.steps`` (an epoch = as many windows as the train split
    holds non-overlapping windows). ``stop_at_step`` writes a checkpoint and returns early (tests use it
    to simulate an interruption). ``on_event(kind, info)`` receives "data", "vae", "step", "eval",
    "checkpoint" and "done" events for progress display. Returns a summary dict (incl. the loss history).
    """
    model_config = model_config or ModelConfig()
    train_config = train_config or TrainConfig()
    if steps is not None and (isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1):
        raise ChoreoError(f"--steps must be a whole number >= 1, got {steps!r}")
    if epochs is not None and not (0 < epochs < math.inf):
        raise ChoreoError(f"--epochs must be a number > 0, got {epochs!r}")
    if train_config.num_threads < 0:
        raise ChoreoError(f"--threads must be >= 0 (0 = torch's default: $OMP_NUM_THREADS, 1 in the CLI unless set), got {train_config.num_threads}")
    run_dir = Path(run_dir)
    dist = Dist()
    emit = on_event if (on_event is not None and dist.is_main) else (lambda kind, info: None)
    if train_config.num_threads > 0:
        torch.set_num_threads(train_config.num_threads)
    checkpoint_path = run_dir / CHECKPOINT
    payload = None
    if resume:
        if not checkpoint_path.is_file():
            raise OutputError(f"{run_dir}: no {CHECKPOINT} to resume from (start without --resume)")
        payload = load_checkpoint(checkpoint_path)
        differ = _configs_differ(payload["config"], asdict(model_config))
        if differ:
            raise ModelError(f"{checkpoint_path}: checkpoint has another model config (differs in {', '.join(differ)}); resume with the same --config")
        saved_train = dict(payload["train_config"])
        ignore = {"steps", "num_threads", "log_every", "checkpoint_minutes"}
        differ = [k for k in _configs_differ(saved_train, json.loads(json.dumps(asdict(train_config)))) if k not in ignore]
        if differ:
            raise ModelError(f"{checkpoint_path}: checkpoint has another train config (differs in {', '.join(differ)}); resume with the same --config")
        seed = int(payload["train_state"]["seed"])
    elif checkpoint_path.exists() or (run_dir / FINAL_MODEL).exists():
        raise OutputError(f"{run_dir}: already holds a training run (use --resume to continue it, or another -o)")
    created_run_dir = None  # the outermost folder this call creates, removed again if the data is unusable
    for folder in (run_dir, *run_dir.parents):
        if folder.exists():
            break
        created_run_dir = folder
    if dist.is_main:
        try:
            run_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"{run_dir}: cannot create the run folder ({exc.strerror or exc})") from None
    dist.barrier()
    log = RunLog(run_dir, dist.is_main)

    # ---- data
    started = time.time()
    try:
        data = TrainingData(data_dir, train_config, cache_dir=cache_dir if cache_dir is not None else run_dir / "cache")
    except ChoreoError:
        if created_run_dir is not None and dist.is_main:  # nothing usable: leave no empty run folder behind
            shutil.rmtree(created_run_dir, ignore_errors=True)
        raise
    summary = data.summary()
    log.line(f"data {data_dir}: {json.dumps(summary)}")
    for name, reason in data.skipped:
        log.line(f"skipped {name}: {reason}")
    for name, reason in data.warnings:
        log.line(f"warning {name}: {reason}")
    for a in data.alignments:
        log.line(f"alignment {json.dumps(a.to_dict())}")
    emit("data", {"summary": summary, "skipped": data.skipped, "warnings": data.warnings, "alignments": data.alignments, "seconds": time.time() - started})
    if payload is not None and payload["train_state"].get("styles") != data.styles:
        raise DataError(f"{data_dir}: styles {data.styles} differ from the checkpoint's {payload['state'].get('styles')}")

    window = train_config.window
    steps_per_epoch = max(1, math.ceil(summary["train_frames"] / window / (train_config.batch_size * dist.world)))
    if payload is not None and steps is None and epochs is None:
        total = int(payload["train_state"]["total_steps"])
    elif steps is not None:
        total = int(steps)
    elif epochs is not None:
        total = max(1, int(round(epochs * steps_per_epoch)))
    else:
        total = train_config.steps

    # ---- model
    torch.manual_seed(seed)
    model = GenDance(model_config).to(dist.device)
    optimizer = torch.optim.AdamW(
        [p for n, p in model.named_parameters() if not n.startswith("pose_vae.")],
        lr=train_config.lr, weight_decay=train_config.weight_decay,
    )
    history: list[dict] = []
    if payload is not None:
        model.load_state_dict(payload["state"])
        optimizer.load_state_dict(payload["optimizer"])
        step = int(payload["train_state"]["step"])
        history = list(payload["train_state"].get("history", []))
        torch.set_rng_state(payload["rng"]["torch"])
        log.line(f"resumed from step {step} of {total}")
    else:
        step = 0
        model.set_statistics(*data.statistics())
        t0 = time.time()
        vae_losses = pretrain_vae(
            model, all_train_poses(data), train_config, seed,
            on_step=lambda s, l: emit("vae", {"step": s + 1, "total": train_config.vae_steps, "losses": l}),
        )
        log.line(f"initial-pose VAE: {train_config.vae_steps} steps in {time.time() - t0:.1f}s, {json.dumps(vae_losses)}")
    for p in model.pose_vae.parameters():
        p.requires_grad_(False)

    net = model
    if dist.enabled:
        net = torch.nn.parallel.DistributedDataParallel(model, device_ids=[dist.local_rank] if dist.device.type == "cuda" else None)

    eval_batch = None
    if train_config.eval_every > 0:
        try:
            eval_batch = to_tensors(
                data.sample_batch(np.random.default_rng([seed, 2]), train_config.eval_windows, window, model_config.style_window, split="test", augment=False),
                dist.device,
            )
        except DataError as exc:  # a clip whose test split is shorter than a window
            log.line(f"no held-out loss: {exc}")

    state = {
        "seed": seed, "step": step, "total_steps": total, "styles": data.styles, "history": history,
        "train_config": json.loads(json.dumps(asdict(train_config))), "data": summary,
        "alignments": [a.to_dict() for a in data.alignments], "world_size": dist.world,
        "train_seconds": float(payload["train_state"].get("train_seconds", 0.0)) if payload else 0.0,
    }

    def checkpoint(reason: str):
        state["step"] = step
        if dist.is_main:
            save_checkpoint(checkpoint_path, model, optimizer, state)
            log.line(f"checkpoint at step {step} ({reason})")
            emit("checkpoint", {"step": step, "path": str(checkpoint_path)})

    if payload is None:
        checkpoint("after VAE pre-training")
    log.line(f"training {total} steps ({steps_per_epoch} steps per epoch, batch {train_config.batch_size} x {dist.world} process(es), window {window})")
    model.train()
    last_checkpoint = time.time()
    tick, tick_step = time.time(), step
    segment_start = time.time()
    running: dict[str, float] = {}
    try:
        while step < total:
            if stop_at_step is not None and step >= stop_at_step:
                break
            for group in optimizer.param_groups:
                group["lr"] = learning_rate(step, total, train_config)
            rng = np.random.default_rng([seed, step, dist.rank])
            batch = to_tensors(data.sample_batch(rng, train_config.batch_size, window, model_config.style_window), dist.device)
            torch.manual_seed(_step_seed(seed, step, dist.rank))  # dropout
            generator = torch.Generator().manual_seed(_step_seed(seed, step, dist.rank, 1))
            losses = net(
                batch, teacher_forcing=teacher_forcing(step, total, train_config),
                detach_feedback=train_config.detach_feedback, use_contrastive=train_config.use_contrastive, generator=generator,
            )
            optimizer.zero_grad(set_to_none=True)
            losses["loss"].backward()
            grad_norm = torch.nn.utils.clip_grad_norm_(model.parameters(), train_config.grad_clip)
            optimizer.step()
            step += 1
            values = {k: v.item() for k, v in losses.items()}
            if not math.isfinite(values["loss"]):
                raise ChoreoError(f"training diverged at step {step} (loss {values['loss']}); lower lr in the config")
            history.append({"step": step, **{k: round(v, 6) for k, v in values.items()}})
            for k, v in values.items():
                running[k] = running.get(k, 0.0) + v
            if step % train_config.log_every == 0 or step == total:
                count = (step - tick_step) or 1
                rate = count / max(1e-9, time.time() - tick)
                means = {k: v / count for k, v in running.items()}
                record = {"step": step, "epoch": round(step / steps_per_epoch, 3), "lr": learning_rate(step - 1, total, train_config),
                          "teacher_forcing": round(teacher_forcing(step - 1, total, train_config), 4), "steps_per_s": round(rate, 3),
                          "grad_norm": round(float(grad_norm), 4), **{k: round(v, 5) for k, v in means.items()}}
                log.metrics(record)
                log.line("step {step} epoch {epoch} ".format(**record) + " ".join(f"{k} {v:.4f}" for k, v in means.items()) + f" {rate:.2f} steps/s")
                running, tick, tick_step = {}, time.time(), step
            emit("step", {"step": step, "total": total, "epoch": step / steps_per_epoch, "losses": values})
            if eval_batch is not None and (step % train_config.eval_every == 0 or step == total):
                held = held_out_loss(model, eval_batch, train_config.use_contrastive)
                log.metrics({"step": step, "held_out": held})
                log.line(f"held-out step {step}: " + " ".join(f"{k} {v:.4f}" for k, v in held.items()))
                emit("eval", {"step": step, "losses": held})
            if time.time() - last_checkpoint >= 60 * train_config.checkpoint_minutes:
                state["train_seconds"] += time.time() - segment_start
                segment_start = time.time()
                checkpoint("periodic")
                last_checkpoint = time.time()
    except KeyboardInterrupt:
        state["train_seconds"] += time.time() - segment_start
        checkpoint("interrupted")
        dist.close()
        raise
    state["train_seconds"] += time.time() - segment_start
    checkpoint("end of run" if step >= total else f"stopped at step {step}")
    final = None
    if step >= total and dist.is_main:
        final = run_dir / FINAL_MODEL
        model.refresh()
        save_generator(model, final, extra={
            "styles": data.styles, "seed": seed, "steps": step, "train_config": state["train_config"], "data_dir": str(data_dir),
            "data": summary, "alignments": state["alignments"], "world_size": dist.world, "train_seconds": round(state["train_seconds"], 1),
            "final_losses": history[-1] if history else {},
        }, force=True)
        log.line(f"wrote {final}")
    dist.barrier()
    dist.close()
    result = {"steps": step, "total_steps": total, "history": history, "model_path": str(final) if final else None,
              "checkpoint": str(checkpoint_path), "data": summary, "train_seconds": state["train_seconds"]}
    emit("done", result)
    return result
