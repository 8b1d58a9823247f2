"""DreamerV3 (1m preset) on gymnasium's Pendulum-v1: mean return of the last 10 episodes after a fixed number of env
steps.

    python benchmarks/dreamer_pendulum.py [--steps 30000] [--train-ratio 64] [--envs 1] [--seed 0] [--set key=value ...]

Pendulum's 200-step episodes always truncate; a return of about -150 is the swing-up optimum,
random actions score about -1200. The goal here is >= -250 within 30k steps.

Settings: the 1m preset and the method's defaults except three, for a budget of about 1.9k
updates (30k steps x train ratio 64 / 1024 replayed steps per update): learning rate 3e-4 with
100 warm-up updates (the method's 4e-5 with 1000 warm-up updates suits runs of 1e5 updates
and more) and imagination from the last 16 steps of each sequence (``imag_last=16``, a
quarter of the cost). ``--set`` changes any ``DreamerConfig`` field, e.g. ``--set lr=4.0e-5
warmup=1000 imag_last=0`` for the method's own values. The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import time

import torch
import yaml

from avist_ma.agents.dreamer.config import DreamerConfig
from avist_ma.agents.dreamer.trainer import DreamerTrainer
from avist_ma.envs.adapters.rows import GymRows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=30_000)
    parser.add_argument("--train-ratio", type=float, default=64.0)
    parser.add_argument("--envs", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--size", default="1m")
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="DreamerConfig overrides")
    parser.add_argument("--out", default=None, help="run folder (TensorBoard logs, checkpoint)")
    args = parser.parse_args()
    overrides = {
        "lr": 3.0e-4,
        "warmup": 100,
        "imag_last": 16,
        **{k: yaml.safe_load(v) for k, _, v in (s.partition("=") for s in args.set)},
    }
    cfg = DreamerConfig(size=args.size, train_ratio=args.train_ratio, **overrides)
    env = GymRows("Pendulum-v1", n_envs=args.envs, seed=args.seed)
    trainer = DreamerTrainer(env, cfg, seed=args.seed, run_dir=args.out)
    t0 = time.perf_counter()
    trainer.train(
        args.steps,
        log_every=25,
        on_log=lambda row: print(
            f"  steps {row['agent_steps']:>6}  updates {row['updates']:>5}  return {row['mean_return']:8.1f}  "
            f"[{row['wall_s']:.0f} s]",
            flush=True,
        ),
    )
    wall = time.perf_counter() - t0
    returns = trainer._returns[-10:]
    print(
        f"Pendulum-v1, {cfg.size} preset, train ratio {cfg.train_ratio:g}, {env.rows} env(s), torch threads "
        f"{torch.get_num_threads()}: "
        f"{trainer.agent.updates} updates in {wall:.0f} s"
    )
    print(
        json.dumps(
            {
                "env": "Pendulum-v1",
                "env_steps": trainer.agent_steps,
                "return": round(sum(returns) / len(returns), 1),
                "wall_s": round(wall, 1),
                "updates_per_s": round(trainer.agent.updates / wall, 2),
                "train_ratio": cfg.train_ratio,
                "size": cfg.size,
                "settings": overrides,
            }
        )
    )


if __name__ == "__main__":
    main()
