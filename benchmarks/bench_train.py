"""Training speed: steps/s of the paper config at the default batch and window, and the projected wall time.

    python benchmarks/bench_train.py [--threads 2] [--steps 20] [--batch 32] [--window 120] [--data DIR]

Uses real windows of the coach pack when it is present (else random tensors of the same shapes). Prints a
table: steps/s, seconds per step, and the projected wall time of the default training (TrainConfig.steps
plus the VAE pre-training).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from choreo.generators.gendance.config import ModelConfig, TrainConfig
from choreo.constants import MUSIC_INPUT_DIM
from choreo.generators.gendance import GenDance
from choreo.generators.gendance.train import pretrain_vae, teacher_forcing


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--batch", type=int, default=TrainConfig.batch_size)
    parser.add_argument("--window", type=int, default=TrainConfig.window)
    parser.add_argument("--data", type=Path, default=Path(__file__).resolve().parents[2] / "shared" / "data" / "coach-v1")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    config = replace(TrainConfig(), batch_size=args.batch, window=args.window, yaw_degrees=(0.0,))
    model = GenDance(ModelConfig())
    optimizer = torch.optim.AdamW(model.parameters(), lr=1e-3)

    if (args.data / "manifest.json").exists():
        from choreo.data import TrainingData

        data = TrainingData(args.data, config, cache_dir=Path("/tmp/choreo-bench-cache"))
        model.set_statistics(*data.statistics())
        source = "real pack windows"

        def batch(step):
            return {k: torch.from_numpy(v) for k, v in data.sample_batch(np.random.default_rng(step), args.batch, args.window, model.window_frames).items()}
    else:
        source = "random tensors"

        def batch(step):
            b, w = args.batch, args.window
            return {"music": torch.randn(b, w, MUSIC_INPUT_DIM), "poses": torch.randn(b, w + 1, 42), "mask": torch.ones(b, w + 1, 42),
                    "reference": torch.randn(b, model.window_frames, 42), "style": torch.randint(0, 10, (b,))}

    rows = []
    for label, tf in (("scheduled sampling (early)", teacher_forcing(0, 100, config)), ("free-running", 0.0)):
        times = []
        for step in range(args.steps + 2):
            t0 = time.perf_counter()
            losses = model(batch(step), teacher_forcing=tf)
            optimizer.zero_grad()
            losses["loss"].backward()
            optimizer.step()
            if step >= 2:  # warm-up steps excluded
                times.append(time.perf_counter() - t0)
        rows.append((label, float(np.median(times))))

    vae_config = replace(config, vae_steps=100)
    t0 = time.perf_counter()
    pretrain_vae(model, np.random.default_rng(0).normal(size=(10000, 42)).astype(np.float32), vae_config, 0)
    vae_seconds = (time.perf_counter() - t0) / 100 * TrainConfig.vae_steps

    print(f"GenDance paper config, batch {args.batch}, window {args.window}, {args.threads} thread(s), {source}")
    print(f"{'mode':<30}{'s/step':>10}{'steps/s':>10}")
    for label, seconds in rows:
        print(f"{label:<30}{seconds:>10.3f}{1 / seconds:>10.2f}")
    mean = float(np.mean([s for _, s in rows]))
    total = TrainConfig.steps * mean + vae_seconds
    print(f"VAE pre-training ({TrainConfig.vae_steps} steps): {vae_seconds:.0f} s")
    print(f"default training ({TrainConfig.steps} steps): projected {total / 60:.0f} min on this machine")


if __name__ == "__main__":
    main()
