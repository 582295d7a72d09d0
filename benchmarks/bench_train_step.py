"""Training-step benchmark: one Adam step (forward, the configured loss, backward, step) per memory layout.

``train`` keeps the model and every batch channels-last; this script shows why, per architecture, batch
size and torch thread count, on generated 64² dungeons with their Zhang-Suen targets and the planes the
architecture takes (``features.model_input``). Each cell is the median wall time of one step in
milliseconds; the ratio divides the contiguous (NCHW) time by the channels-last one (> 1: channels-last
is faster); the epoch column is 10,000 maps at the channels-last time. Prints a Markdown table.

    python benchmarks/bench_train_step.py [--quick] [--threads 1 2] [--batch 32 128]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np
from timing import median_ms  # benchmarks/timing.py, beside this script


def main(argv: list[str] | None = None) -> int:
    import torch

    from companion.learning.config import load_config
    from companion.learning.dataset import zhang_suen_targets
    from companion.learning.model import build_model
    from companion.learning.train import make_loss
    from companion.maps.dungeon import generate_dungeons
    from companion.skeleton.arch import get_arch
    from companion.skeleton.features import model_input

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats (a smoke run)")
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2], help="torch threads to try")
    parser.add_argument("--batch", type=int, nargs="+", default=[32, 128], help="batch sizes to try")
    parser.add_argument("--arch", nargs="+", default=["skelunet-paper", "skelunet-fast"])
    args = parser.parse_args(argv)

    maps, _ = generate_dungeons(max(args.batch), seed=11)
    targets = torch.from_numpy(zhang_suen_targets(maps).astype(np.float32))[:, None]
    cfg = load_config(Path(__file__).resolve().parents[1] / "configs" / "skelunet.toml").train
    loss_fn = make_loss(cfg, torch.device("cpu"))  # the shipped recipe's BCE
    repeats, warmup = (3, 1) if args.quick else (15, 3)
    lines = [
        f"bench_train_step: median ms per Adam step, {os.cpu_count()} CPUs, torch {torch.__version__}",
        "",
        "| arch | threads | batch | contiguous (ms) | channels-last (ms) | contiguous / channels-last "
        "| epoch of 10,000 maps, channels-last (s) |",
        "|---|---|---|---|---|---|---|",
    ]
    for name in args.arch:
        arch = get_arch(name)
        planes = torch.from_numpy(model_input(maps, arch))
        for threads in args.threads:
            torch.set_num_threads(threads)
            for batch in args.batch:
                x, t = planes[:batch], targets[:batch]
                ms = {}
                for layout in (torch.contiguous_format, torch.channels_last):
                    torch.manual_seed(0)
                    model = build_model(arch).to(memory_format=layout)
                    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
                    xb = x.contiguous(memory_format=layout)

                    def step(model=model, opt=opt, xb=xb, t=t) -> None:
                        loss = loss_fn(model(xb)[..., :64, :64], t)
                        opt.zero_grad(set_to_none=True)
                        loss.backward()
                        opt.step()

                    ms[layout] = median_ms(step, repeats, warmup)
                c, cl = ms[torch.contiguous_format], ms[torch.channels_last]
                lines.append(
                    f"| {name} | {threads} | {batch} | {c:.1f} | {cl:.1f} | {c / cl:.2f} "
                    f"| {cl * 10_000 / batch / 1e3:.1f} |"
                )
                print(lines[-1], flush=True)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
