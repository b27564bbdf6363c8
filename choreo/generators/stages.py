"""One training loop for the stages of any family: step and time budget, learning-rate schedule, logs,
held-out evaluations, checkpoints and resume.

A family describes each stage of its training as a :class:`Stage` (what to optimise and how one step's
loss is computed); :func:`run_stage` runs it. The loop knows no family. A stage checkpoints itself to
``RUN_DIR/<name>-stage.pt`` every few minutes and when it ends; run again, an interrupted stage resumes
at its step and a finished one is skipped (its final evaluation is returned from the file).

Used by the tokens family (tokenizer, then prior). The paper's GenDance keeps its own loop in
``choreo.generators.gendance.train`` (distributed training, scheduled sampling, exact resume of its random streams); the
motion graph has no gradient stage (its style encoder: ``choreo.style_encoder.train_style_encoder``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

import torch

from ..io_utils import atomic_path


@dataclass(frozen=True)
class LoopConfig:
    """How the loop paces a stage."""

    warmup_steps: int = 100  # linear warm-up of the learning rate
    log_every: int = 50  # steps between log lines
    eval_every: int = 500  # steps between held-out evaluations (0: only at the end)
    checkpoint_minutes: float = 3.0  # write the stage checkpoint at least this often


@dataclass
class Stage:
    """One stage: ``module`` is trained by ``optimizer`` for ``max_steps`` steps or ``budget_s`` seconds
    (whichever comes first; 0 = no time limit). ``loss(step)`` computes one step's loss (a scalar
    tensor) and a short text for the log; ``evaluate()`` returns held-out numbers. The learning rate
    of every parameter group follows a warm-up and a cosine over the stage's progress, from the group's
    ``peak_lr`` (its initial ``lr``)."""

    name: str
    module: torch.nn.Module
    optimizer: torch.optim.Optimizer
    max_steps: int
    budget_s: float
    loss: Callable[[int], tuple[torch.Tensor, str]]
    evaluate: Callable[[], dict]
    clip_norm: float = 1.0


def progress(step: int, steps: int, elapsed: float, budget_s: float) -> float:
    """Share of the stage done: the larger of steps / max_steps and elapsed / budget, at most 1."""
    done = step / max(1, steps)
    if budget_s > 0:
        done = max(done, elapsed / budget_s)
    return min(1.0, done)


def learning_rate(peak: float, step: int, warmup: int, done: float) -> float:
    """Linear warm-up over ``warmup`` steps, then a cosine from ``peak`` to 2 % of it at ``done`` = 1."""
    warm = min(1.0, (step + 1) / max(1, warmup))
    return peak * warm * (0.02 + 0.98 * 0.5 * (1 + math.cos(math.pi * done)))


def _save(obj: dict, path: Path) -> None:
    with atomic_path(path, force=True) as tmp:
        torch.save(obj, tmp)


def run_stage(stage: Stage, run_dir: str | Path, config: LoopConfig, log: Callable[[str], None] = print) -> dict:
    """Run (or resume, or skip when finished) one stage; returns its final evaluation plus ``steps`` and
    ``seconds``. The module is left in eval mode."""
    path = Path(run_dir) / f"{stage.name}-stage.pt"
    for group in stage.optimizer.param_groups:
        group.setdefault("peak_lr", group["lr"])
    step, elapsed = 0, 0.0
    saved: Optional[dict] = torch.load(path, map_location="cpu", weights_only=True) if path.is_file() else None
    if saved is not None:
        stage.module.load_state_dict(saved["model"])
        stage.optimizer.load_state_dict(saved["optimizer"])
        step, elapsed = int(saved["step"]), float(saved["elapsed"])
        if saved.get("done"):
            stage.module.eval()
            log(f"{stage.name}: finished stage found in {path} ({step} steps), skipped")
            return dict(saved.get("eval") or {})
        log(f"{stage.name}: resumed at step {step} ({elapsed:.0f} s)")

    def checkpoint(done: bool, result: Optional[dict] = None) -> None:
        _save({"model": stage.module.state_dict(), "optimizer": stage.optimizer.state_dict(), "step": step,
               "elapsed": time.time() - started, "done": done, "eval": result}, path)  # fmt: skip

    stage.module.train()
    started, last_save = time.time() - elapsed, time.time()
    while True:
        elapsed = time.time() - started
        done = progress(step, stage.max_steps, elapsed, stage.budget_s)
        if done >= 1.0:
            break
        for group in stage.optimizer.param_groups:
            group["lr"] = learning_rate(group["peak_lr"], step, config.warmup_steps, done)
        loss, text = stage.loss(step)
        stage.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_([p for g in stage.optimizer.param_groups for p in g["params"]], stage.clip_norm)
        stage.optimizer.step()
        if step % config.log_every == 0:
            log(f"{stage.name} step {step:6d}  {text}  lr {stage.optimizer.param_groups[0]['lr']:.2e}  {elapsed:.0f} s")
        if config.eval_every and step % config.eval_every == 0 and step:
            stage.module.eval()
            log(f"{stage.name} eval step {step}: {stage.evaluate()}")
            stage.module.train()
        step += 1
        if time.time() - last_save > config.checkpoint_minutes * 60:
            checkpoint(False)
            last_save = time.time()
    stage.module.eval()
    result = stage.evaluate()
    result.update(steps=step, seconds=round(time.time() - started, 1))
    log(f"{stage.name} done: {result}")
    checkpoint(True, result)
    return result
