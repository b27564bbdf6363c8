"""Train a style encoder (style learner + codebook) alone with the contrastive loss, and save it.

    python scripts/train_encoder.py DATA OUT.pt [--steps 2000] [--seed 0] [--exclude-style locking]

The encoder is the part of choreo that style files are fitted with; every generator family built on it
(choreo.generators) reads the same style files. ``--exclude-style`` leaves a style out entirely (the
leave-one-style-out experiment of the README).
"""

from __future__ import annotations

import argparse
import sys
import time

import torch

from choreo.data import DataConfig
from choreo.data import TrainingData
from choreo.errors import ChoreoError
from choreo.io_utils import atomic_path
from choreo.style_encoder import EncoderConfig, train_style_encoder


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data")
    parser.add_argument("out")
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--batch", type=int, default=48)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--exclude-style", action="append", default=[])
    parser.add_argument("--cache", default=None, help="music feature cache folder")
    parser.add_argument("--tiny", action="store_true", help="tiny sizes (tests)")
    parser.add_argument("--redistributable", action="store_true", help="only the clips whose terms allow redistribution")
    parser.add_argument("--force", action="store_true")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    try:
        data = TrainingData(args.data, DataConfig(), cache_dir=args.cache, exclude_styles=tuple(args.exclude_style))
        if args.redistributable:
            from choreo.generators.graph.build import keep_redistributable

            keep_redistributable(data)
        config = EncoderConfig.tiny() if args.tiny else EncoderConfig()
        started = time.time()

        def log(step: int, losses: dict) -> None:
            if step % 100 == 0 or step == args.steps - 1:
                print(f"step {step:5d}  contrastive {losses['contrastive']:.4f}  {time.time() - started:.0f} s", flush=True)

        encoder = train_style_encoder(data, config, steps=args.steps, batch_size=args.batch, seed=args.seed, on_step=log)
        payload = encoder.payload()
        payload["extra"] = {"styles": data.styles, "excluded_styles": list(args.exclude_style), "steps": args.steps, "seed": args.seed,
                            "redistributable": bool(args.redistributable)}
        with atomic_path(args.out, args.force) as tmp:
            torch.save(payload, tmp)
    except ChoreoError as exc:
        print(f"error: {exc}", file=sys.stderr)
        raise SystemExit(1) from None
    print(f"wrote {args.out} (fingerprint {encoder.fingerprint})")


if __name__ == "__main__":
    main()
