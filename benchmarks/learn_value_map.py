"""A camera pointer learned by regression: the value map of each pointing, fit to random pointing's choices.

    python benchmarks/learn_value_map.py [--seeds 0 1 2] [--jobs 2] [--collect 24] [--episodes 10]
        [--rounds 1] [--discount 0] [--explore 0.2] [--out runs/value_map] [--records] [--set KEY=VALUE ...]

Per seed, ``agent=value_map`` of ``avist-ma train`` (``avist_ma/agents/value_map.py`` says why,
``value_map_trainer.py`` how; its run folder is ``<out>/seed<seed>/``):

1. flies uniform random pointing (seeded by the seed) on ``experiment=inspector_camera``'s training mix, ``--collect``
   episodes of 600 s on each target (its Gateway and three procedural stations), and records every pointing: the
   camera image, the pixel pointed at and its hold rate (the area its agent saw first until it pointed again, per
   second of the hold + ``--hold-offset``);
2. fits a :class:`ValueMap` to those samples (``--epochs``, seeded); with ``--rounds R``, R - 1 more rounds each
   collect as many episodes flown by the last fit (as it flies in step 3) and refit on every sample so far; with
   ``--discount`` above 0 each fit is of the pointing's return instead of its rate (:func:`fit_value_map_returns`,
   ``--sweeps`` of fitted Q-iteration, ``--sweep-epochs`` each);
3. flies it ``--episodes`` episodes of 600 s on the Gateway, the ISS and Venus Express (``--eval-seed`` 1000, as
   ``look_rules.py`` and ``learn_inspect.py`` fly), pointing at its best pixel, or with probability ``--explore`` at
   a uniform draw; on the Gateway also with no exploration.

Prints per seed and target the median reachable coverage at 600 s (its minimum), the delta-v per craft and the
collisions, then the median over seeds; the budget is the random pointing's decisions and the pointings among them.
``--records`` keeps each seed's figures in ``benchmarks/records/<out's name>/seed<seed>.json``; ``--reuse`` takes a
seed's value map from ``<out>/seed<seed>/checkpoint.pt`` (and its budget from ``budget.json`` beside it) instead of
collecting and fitting it again. ``--mean-of MAP...`` only flies the mean of the value maps given (``value_map_*.pt``
files of the runs) at its best pixel, on ``--targets``.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import sys
from pathlib import Path

import numpy as np
import torch
import torch.nn as nn

sys.path.insert(0, str(Path(__file__).parent))
from common import RECORDS, composed, write_record  # noqa: E402
from learn_inspect import TARGETS, fly  # noqa: E402
from look_rules import pointing  # noqa: E402

from avist_ma.agents.learners import checkpoint_info  # noqa: E402
from avist_ma.agents.value_map import ValueMapPointer, load_value_map  # noqa: E402


def flown(cfg, pointer, episodes: int, seed: int) -> dict:
    """Figures of one batch of episodes."""
    result = fly(pointing(cfg), pointer, episodes, seed)
    final = result["curve"][-1]
    return {
        "median": float(np.median(final)),
        "min": float(final.min()),
        "delta_v": result["delta_v"],
        "collisions": result["collisions"],
        "final": final.tolist(),
    }


def learn(seed: int, args, out: Path) -> tuple[object, dict]:
    """Trains ``agent=value_map`` (``avist_ma/agents/value_map_trainer.py``) for ``--rounds`` rounds on
    ``experiment=inspector_camera``'s training mix into ``<out>/seed<seed>/``; returns its last fit and its budget."""
    from avist_ma.agents import value_map_trainer

    cfg, _ = composed(["experiment=inspector_camera", *args.set])
    agent = {
        "name": "value_map",
        "n_envs": args.collect,
        "explore": args.explore,
        "epochs": args.epochs,
        "hold_offset": args.hold_offset,
        "discount": args.discount,
        "sweeps": args.sweeps,
        "sweep_epochs": args.sweep_epochs,
        "device": "cpu",
    }
    run = out / f"seed{seed}"
    path = value_map_trainer.train(pointing(cfg), agent, run, seed=seed, rounds=args.rounds, progress=False)
    history = checkpoint_info(path)["history"]
    fits = [row for row in history if "fit_loss" in row]
    budget = {
        "decisions": history[-1]["agent_steps"],
        "pointings": history[-1]["pointings"],
        "collect_s": round(sum(row["fly_s"] for row in history), 1),
        "fit_s": round(sum(row["fit_s"] for row in fits), 1),
        "loss_first": fits[-1]["fit_loss_first"],
        "loss_last": fits[-1]["fit_loss"],
    }
    return value_map_trainer.load_policy(path).net, budget


def run_seed(seed: int, args) -> dict:
    torch.set_num_threads(1)
    from avist_ma.agents import value_map_trainer

    out = Path(args.out)
    path = out / f"seed{seed}" / "checkpoint.pt"
    if args.reuse and path.is_file():
        net, budget = value_map_trainer.load_policy(path).net, json.loads((path.parent / "budget.json").read_text())
    else:
        net, budget = learn(seed, args, out)
        (path.parent / "budget.json").write_text(json.dumps(budget))
    figures = {}
    for target in args.targets:
        cfg, _ = composed(["experiment=inspector_camera", f"target={target}", *args.set])
        figures[target] = flown(cfg, ValueMapPointer(net, args.explore, seed), args.episodes, args.eval_seed)
        if target == "gateway" and args.explore > 0:
            figures["gateway_best_pixel"] = flown(cfg, ValueMapPointer(net, 0.0, seed), args.episodes, args.eval_seed)
    record = {"seed": seed, "budget": budget, "figures": figures, "settings": vars(args)}
    if args.records:
        write_record(RECORDS / out.name / f"seed{seed}.json", record)
    return record


def run_mean(args) -> dict:
    """The maps of ``--mean-of`` as one pointer: each agent points at the best pixel of their mean (explore 0)."""
    torch.set_num_threads(1)
    pointer = ValueMapPointer(MeanMap([load_value_map(path)[0] for path in args.mean_of]), 0.0)
    figures = {}
    for target in args.targets:
        cfg, _ = composed(["experiment=inspector_camera", f"target={target}", *args.set])
        figures[target] = flown(cfg, pointer, args.episodes, args.eval_seed)
    record = {"maps": list(args.mean_of), "figures": figures, "settings": vars(args)}
    if args.records:
        write_record(RECORDS / Path(args.out).name / "mean.json", record)
    return record


class MeanMap(nn.Module):
    """The mean of several value maps' pixel values (each the log of a rate, so a geometric mean of rates)."""

    def __init__(self, nets) -> None:
        super().__init__()
        self.nets, self.channels = nn.ModuleList(nets), nets[0].channels

    def forward(self, images):
        return torch.stack([net(images) for net in self.nets]).mean(0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--jobs", type=int, default=2, help="seeds at once, one torch thread each")
    parser.add_argument("--collect", type=int, default=24, help="random pointing episodes per training target")
    parser.add_argument("--episodes", type=int, default=10, help="evaluation episodes per seed and target")
    parser.add_argument("--eval-seed", type=int, default=1000, help="the evaluation episodes' seed")
    parser.add_argument("--epochs", type=int, default=30)
    parser.add_argument("--rounds", type=int, default=1, help="collections: random pointing, then the last fit's")
    parser.add_argument("--hold-offset", type=float, default=5.0, help="s added to each hold's length in its rate")
    parser.add_argument("--discount", type=float, default=0.0, help="per second; above 0 fits returns, not rates")
    parser.add_argument("--sweeps", type=int, default=3, help="fitted Q-iteration sweeps with --discount")
    parser.add_argument("--sweep-epochs", type=int, default=10, help="epochs per sweep with --discount")
    parser.add_argument("--explore", type=float, default=0.2, help="probability of a uniform pointing instead")
    parser.add_argument("--targets", nargs="+", default=list(TARGETS))
    parser.add_argument("--out", default="runs/value_map")
    parser.add_argument("--records", action="store_true")
    parser.add_argument("--reuse", action="store_true")
    parser.add_argument("--mean-of", nargs="+", help="only fly the mean of these value_map_*.pt maps")
    parser.add_argument("--set", nargs="*", default=[], help="config overrides (KEY=VALUE)")
    args = parser.parse_args()
    if min(args.collect, args.episodes, args.epochs, args.jobs, args.rounds) < 1:
        parser.error("--collect, --episodes, --epochs, --jobs and --rounds are at least 1")
    if not 0.0 <= args.discount < 1.0 or args.sweeps < 0 or args.sweep_epochs < 1:
        parser.error("--discount is in [0, 1), --sweeps at least 0 and --sweep-epochs at least 1")
    if args.mean_of:
        for name, f in run_mean(args)["figures"].items():
            print(
                f"mean of {len(args.mean_of)} maps, best pixel: {name} {f['median']:.3f} ({f['min']:.3f}), "
                f"{f['delta_v']:.1f} m/s, {f['collisions']} collisions"
            )
        return
    with mp.get_context("spawn").Pool(min(args.jobs, len(args.seeds))) as pool:
        records = pool.starmap(run_seed, [(seed, args) for seed in args.seeds])
    for record in records:
        b = record["budget"]
        print(
            f"seed {record['seed']}: {b['pointings']} pointings in {b['decisions']:,} decisions "
            f"(collected in {b['collect_s']:.0f} s, fit in {b['fit_s']:.0f} s; last fit's loss {b['loss_first']:.3f} "
            f"-> {b['loss_last']:.3f})"
        )
        for name, f in record["figures"].items():
            print(
                f"  {name:<18} {f['median']:.3f} ({f['min']:.3f}), {f['delta_v']:.1f} m/s, {f['collisions']} collisions"
            )
    summary = {
        name: float(np.median([r["figures"][name]["median"] for r in records])) for name in records[0]["figures"]
    }
    print("median of seeds: " + ", ".join(f"{name} {v:.3f}" for name, v in summary.items()))
    print(json.dumps({"seeds": args.seeds, "median_of_seeds": summary}))


if __name__ == "__main__":
    main()
