"""``choreo train DATA -o RUN_DIR``: train the GenDance model on a folder of coach clips."""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Annotated, Optional

import typer

from ._common import Quiet, command, console, out


@command("train")
def train_command(
    data: Annotated[Path, typer.Argument(help="Training data: the coach pack (with manifest.json) or DATA/<style>/<clip>.<motion> folders.")],
    run_dir: Annotated[Path, typer.Option("--out", "-o", help="Run folder: checkpoint.pt, model.pt, train.log, metrics.jsonl.")],
    config: Annotated[str, typer.Option("--config", "-c", help="choreo (default: the recipe of the shipped gendance-v2: the paper's sizes + FiLM style conditioning, beat-accent, pose-spread and style-consistency losses), paper (the paper's recipe, gendance-v1), tiny, or a JSON file {base, model, train}.")] = "choreo",
    epochs: Annotated[Optional[float], typer.Option("--epochs", help="Train this many epochs (an epoch = the train split's worth of windows).")] = None,
    steps: Annotated[Optional[int], typer.Option("--steps", help="Train this many optimiser steps (default: the config's).")] = None,
    seed: Annotated[int, typer.Option("--seed", "-s", min=0, help="Random seed: the same seed and data give the same model.")] = 0,
    resume: Annotated[bool, typer.Option("--resume", help="Continue the run in RUN_DIR exactly where its checkpoint stopped.")] = False,
    no_contrastive: Annotated[bool, typer.Option("--no-contrastive", help="Ablation: train without the contrastive style loss.")] = False,
    cache: Annotated[Optional[Path], typer.Option("--cache", help="Folder for cached music features (default RUN_DIR/cache).")] = None,
    threads: Annotated[int, typer.Option("--threads", help="Torch threads per process (0 = $OMP_NUM_THREADS, which choreo sets to 1 when it is unset).")] = 0,
    quiet: Quiet = False,
) -> None:
    """Train a model on coach clips: writes [bold]RUN/model.pt[/] (use it with --model RUN/model.pt), plus checkpoint.pt, train.log, metrics.jsonl.

    First the initial-pose VAE is pre-trained, then the whole model, with a checkpoint every few
    minutes: an interrupted run continues with --resume. Run it under torchrun for several processes.

    Examples:

      choreo train ../data/coach-v1 -o runs/mine                    (the shipped model's recipe)

      choreo train ../data/coach-v1 -o runs/paper --config paper    (the paper's recipe)

      choreo train my-styles/ -o runs/quick --config tiny --steps 300

      choreo train ../data/coach-v1 -o runs/mine --resume
    """
    import dataclasses

    from ..generators.gendance.config import named_config
    from ..errors import ChoreoError
    from ..generators.gendance.train import train

    if epochs is not None and steps is not None:
        raise ChoreoError("give --epochs or --steps, not both")
    run = named_config(config)
    train_config = run.train
    if no_contrastive:
        train_config = dataclasses.replace(train_config, use_contrastive=False)
    if threads:
        train_config = dataclasses.replace(train_config, num_threads=threads)
    is_main = int(os.environ.get("RANK", "0")) == 0
    quiet = quiet or not is_main

    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    bar = Progress(
        TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), TimeRemainingColumn(),
        TextColumn("{task.fields[info]}"), console=console, disable=quiet,
    )
    tasks: dict[str, int] = {}
    started = [time.time(), 0]

    def on_event(kind: str, info: dict) -> None:
        if quiet:
            return
        if kind == "data":
            s = info["summary"]
            console.print(
                f"data: {s['clips']} clips, {len(s['styles'])} styles, {s['train_frames']} train / {s['test_frames']} held-out frames, "
                f"{s['with_audio']} with audio, {s['with_beats_only']} with beats only ({info['seconds']:.1f}s)"
            )
            for name, reason in info["skipped"]:
                console.print(f"[yellow]warning:[/] skipped {name}: {reason}", soft_wrap=True)
            for name, reason in info["warnings"]:
                console.print(f"[yellow]warning:[/] {name}: {reason}", soft_wrap=True)
            corrected = [a for a in info["alignments"] if a.correction_s]
            if info["alignments"]:
                console.print(f"music offsets checked on {len(info['alignments'])} clips, corrected on {len(corrected)} (see train.log)")
        elif kind == "vae":
            if "vae" not in tasks:
                tasks["vae"] = bar.add_task("pose VAE", total=info["total"], info="")
            if info["step"] % 50 == 0 or info["step"] == info["total"]:
                bar.update(tasks["vae"], completed=info["step"], info=f"l1 {info['losses']['vae_l1']:.3f} kl {info['losses']['vae_kl']:.2f}")
        elif kind == "step":
            if "train" not in tasks:
                tasks["train"] = bar.add_task("train", total=info["total"], completed=info["step"] - 1, info="")
                started[:] = [time.time(), info["step"] - 1]
            l = info["losses"]
            rate = (info["step"] - started[1]) / max(1e-9, time.time() - started[0])
            bar.update(
                tasks["train"], completed=info["step"],
                info=f"epoch {info['epoch']:.1f} loss {l['loss']:.3f} pose {l['pose']:.3f} vel {l['velocity']:.3f} energy {l['energy']:.3f} "
                f"contr {l['contrastive']:.3f} {rate:.2f} steps/s",
            )
        elif kind == "eval":
            l = info["losses"]
            bar.console.print(f"held-out at step {info['step']}: pose {l['pose']:.4f} velocity {l['velocity']:.4f} contrastive {l['contrastive']:.4f}")

    with bar:
        result = train(
            data, run_dir, run.model, train_config, seed=seed, resume=resume, steps=steps, epochs=epochs,
            cache_dir=cache, on_event=on_event,
        )
    if is_main and not quiet:
        if result["model_path"]:
            out.print(f"wrote {result['model_path']} ({result['steps']} steps, {result['train_seconds'] / 60:.1f} min)")
        else:
            out.print(f"stopped at step {result['steps']} of {result['total_steps']}: continue with --resume")
