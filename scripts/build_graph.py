"""Build a motion-graph model (choreo.generators.graph) from the coach pack and a trained style encoder.

    python scripts/build_graph.py DATA ENCODER.pt OUT.pt [--exclude-style locking] [--baseline] [--redistributable]

``--baseline`` builds the random-real-window baseline family from the same bank instead.
``--redistributable`` keeps only the clips whose terms in the pack's manifest allow redistribution
(``choreo.generators.graph.build.redistributable``), so the model file may be shared.
"""

from __future__ import annotations

import argparse
import sys
import time

import torch

from choreo.data import DataConfig
from choreo.data import TrainingData
from choreo.errors import ChoreoError
from choreo.generators import save_generator
from choreo.generators.baseline import BaselineGenerator
from choreo.generators.graph import GraphConfig, GraphGenerator
from choreo.style_encoder import load_encoder


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data")
    parser.add_argument("encoder")
    parser.add_argument("out")
    parser.add_argument("--exclude-style", action="append", default=[])
    parser.add_argument("--cache", default=None)
    parser.add_argument("--baseline", action="store_true")
    parser.add_argument("--max-style-seconds", type=float, default=GraphConfig.max_style_seconds)
    parser.add_argument("--redistributable", action="store_true")
    parser.add_argument("--force", action="store_true")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    started = time.time()
    try:
        encoder = load_encoder(args.encoder)
        data = TrainingData(args.data, DataConfig(yaw_degrees=(0.0,)), cache_dir=args.cache, exclude_styles=tuple(args.exclude_style))
        if args.redistributable:
            from choreo.generators.graph.build import keep_redistributable

            left_out = keep_redistributable(data)
            print(f"--redistributable: {len(data.clips)} clips kept ({', '.join(data.styles)}), {len(left_out)} left out")
        report: dict = {}
        if args.baseline:
            model = BaselineGenerator.build(data, encoder)
        else:
            model = GraphGenerator.build(data, encoder, GraphConfig(max_style_seconds=args.max_style_seconds), report=report)
        extra = {"styles": data.styles, "excluded_styles": list(args.exclude_style), "data_dir": str(args.data),
                 "train_config": {"test_fraction": data.config.test_fraction}, "data": data.summary(),
                 "redistributable": bool(args.redistributable), "bank": report}
        save_generator(model, args.out, extra=extra, force=args.force)
    except ChoreoError as exc:
        print(f"error: {exc}", file=sys.stderr)
        raise SystemExit(1) from None
    moves = getattr(model, "n_moves", None)
    print(f"wrote {args.out}: {model.family}, {len(model.bank.poses)} frames" + (f", {moves} moves" if moves else "") + f" in {time.time() - started:.0f} s")


if __name__ == "__main__":
    main()
