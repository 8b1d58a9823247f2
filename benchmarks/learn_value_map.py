"""A camera pointer learned by regression: the value map of each pointing, fit to random pointing's choices.

    python benchmarks/learn_value_map.py [--seeds 0 1 2] [--jobs 2] [--collect 24] [--episodes 10]
        [--rounds 1] [--discount 0] [--explore 0.2] [--out runs/value_map] [--records] [--set KEY=VALUE ...]

Per seed (``avist_ma/agents/value_map.py`` says why and how):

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
seed's value map from ``<out>/seed<seed>/value_map.pt`` instead of collecting and fitting it again.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from common import RECORDS, composed, write_record  # noqa: E402
from learn_inspect import TARGETS, fly  # noqa: E402
from look_rules import RandomPointer, pointing  # noqa: E402

from avist_ma.agents.value_map import (  # noqa: E402
    RATE_SECONDS,
    PointingRecorder,
    ValueMapPointer,
    fit_value_map,
    fit_value_map_returns,
    load_value_map,
    save_value_map,
)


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


def collect(recorder: PointingRecorder, args, seed: int, round_: int) -> int:
    """Flies ``recorder``'s pointer ``--collect`` episodes on each training target; returns the decisions flown."""
    base, _ = composed(["experiment=inspector_camera", *args.set])
    targets = base.target_mix or (base.target,)
    for i, target in enumerate(targets):
        cfg, _ = composed(["experiment=inspector_camera", f"env.target={target}", *args.set])
        fly(pointing(cfg), recorder, args.collect, 2000 + 100 * seed + 10 * round_ + i)
    return (
        args.collect * len(targets) * base.n_agents * int(round(base.episode_seconds / base.inspector.decision_seconds))
    )


def fit(recorder: PointingRecorder, args, seed: int):
    """The value map of every sample so far, its losses and its first targets (the one-step regression's)."""
    if args.discount == 0:
        images, actions, rates = recorder.arrays(args.hold_offset)
        net, losses = fit_value_map(images, actions, rates, epochs=args.epochs, seed=seed)
        return net, losses, np.log1p(rates * RATE_SECONDS)
    images, actions, areas, seconds, after = recorder.transitions()
    net, losses = fit_value_map_returns(
        images, actions, areas, seconds, after, args.discount, args.sweeps, args.epochs, args.sweep_epochs, seed
    )
    return net, losses, np.log1p(areas)


def learn(seed: int, args, out: Path) -> tuple[object, dict]:
    """Collects random pointing on the training mix and fits the value map; with ``--rounds`` R, R - 1 more rounds
    each collect as many episodes flown by the last fit (``--explore``) and refit on all samples so far. Saves the
    last fit; returns it and its budget."""
    start, decisions, collect_s = time.time(), 0, 0.0
    recorder = PointingRecorder(RandomPointer(seed))  # its samples gather over the rounds
    for round_ in range(args.rounds):
        began = time.time()
        decisions += collect(recorder, args, seed, round_)
        collect_s += time.time() - began
        net, losses, target = fit(recorder, args, seed)
        recorder.pointer = ValueMapPointer(net, args.explore, seed + 1000 * (round_ + 1))
    budget = {
        "decisions": decisions,
        "pointings": len(recorder.samples),
        "collect_s": round(collect_s, 1),
        "fit_s": round(time.time() - start - collect_s, 1),
        "loss_first": losses[0],
        "loss_last": losses[-1],
        "rate_var" if args.discount == 0 else "area_var": float(np.var(target)),
    }
    save_value_map(out / f"seed{seed}" / "value_map.pt", net, {"seed": seed, **budget, "settings": vars(args)})
    return net, budget


def run_seed(seed: int, args) -> dict:
    import torch

    torch.set_num_threads(1)
    out = Path(args.out)
    path = out / f"seed{seed}" / "value_map.pt"
    if args.reuse and path.is_file():
        net, info = load_value_map(path)
        budget = {k: v for k, v in info.items() if k not in ("seed", "settings")}
    else:
        net, budget = learn(seed, args, out)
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
    parser.add_argument("--set", nargs="*", default=[], help="config overrides (KEY=VALUE)")
    args = parser.parse_args()
    if min(args.collect, args.episodes, args.epochs, args.jobs, args.rounds) < 1:
        parser.error("--collect, --episodes, --epochs, --jobs and --rounds are at least 1")
    if not 0.0 <= args.discount < 1.0 or args.sweeps < 0 or args.sweep_epochs < 1:
        parser.error("--discount is in [0, 1), --sweeps at least 0 and --sweep-epochs at least 1")
    with mp.get_context("spawn").Pool(min(args.jobs, len(args.seeds))) as pool:
        records = pool.starmap(run_seed, [(seed, args) for seed in args.seeds])
    for record in records:
        b = record["budget"]
        print(
            f"seed {record['seed']}: {b['pointings']} pointings in {b['decisions']:,} random decisions "
            f"(collected in {b['collect_s']:.0f} s, fit in {b['fit_s']:.0f} s; loss {b['loss_first']:.3f} -> "
            f"{b['loss_last']:.3f}, first target variance {b.get('rate_var', b.get('area_var')):.3f})"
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
