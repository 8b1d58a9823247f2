"""Speed of a value-map pointer's flight: the map's convolutions on the pointing agents alone against on every agent.

    python benchmarks/value_map_pointer_speed.py [--envs 64] [--decisions 60] [--target gateway] [--width 32]

A look inspector counts an agent's action only at the decisions where it points (about one in thirty), so
:meth:`ValueMapPointer.best` runs the map on those agents alone (the observation's ``choosing`` flag). This flies
``experiment=inspector_camera``'s env (the 32 x 32 panorama) on ``--target`` with a map of ``--width`` channels
(untrained: the cost does not depend on the weights) both ways, alternating blocks of 10 decisions on two envs
built alike after 10 untimed ones, and prints ms per decision of each (the env's step and the pointer's), the
pointer's share and the ratio, measured side by side. One process; set OMP_NUM_THREADS=1 to match training. The
last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).parent))
from common import composed  # noqa: E402

from avist_ma.agents.value_map import ValueMap, ValueMapPointer  # noqa: E402
from avist_ma.envs.factory import build_core  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, default=64)
    parser.add_argument("--decisions", type=int, default=60, help="decisions flown each way (blocks of 10)")
    parser.add_argument("--target", default="gateway")
    parser.add_argument("--width", type=int, default=32, help="the map's channels (agent.width)")
    args = parser.parse_args()
    cfg = composed(["experiment=inspector_camera", f"env.target={args.target}", "env.target_mix=[]"])[0]
    torch.manual_seed(0)
    pointer = ValueMapPointer(ValueMap(4, width=args.width))
    ways = {"pointing agents": lambda env, obs: obs, "every agent": lambda env, obs: None}
    envs = {way: build_core(cfg, n_envs=args.envs, seed=0) for way in ways}
    obs = {way: env.reset() for way, env in envs.items()}
    for way, env in envs.items():  # warm up (first pointings of every agent, lazy buffers), untimed
        for _ in range(10):
            obs[way] = env.step(pointer.act(env, obs[way])).observation
    spent = {way: {"pointer": 0.0, "step": 0.0} for way in ways}
    pointings = {way: 0 for way in ways}
    for _ in range(-(-args.decisions // 10)):
        for way, flags in ways.items():
            env = envs[way]
            for _ in range(10):
                t0 = time.perf_counter()
                action = pointer.act(env, flags(env, obs[way]))
                t1 = time.perf_counter()
                obs[way] = env.step(action).observation
                spent[way]["pointer"] += t1 - t0
                spent[way]["step"] += time.perf_counter() - t1
                pointings[way] += int(env.choice.choosing.sum()) if hasattr(env, "choice") else 0
    flown = -(-args.decisions // 10) * 10
    rows = {}
    for way in ways:
        total = spent[way]["pointer"] + spent[way]["step"]
        rows[way] = {
            "ms_per_decision": 1e3 * total / flown,
            "pointer_share": spent[way]["pointer"] / total,
            "agent_decisions_per_s": flown * args.envs * cfg.n_agents / total,
        }
        print(
            f"map on {way:>15}: {rows[way]['ms_per_decision']:7.1f} ms a decision of {args.envs} envs "
            f"({rows[way]['agent_decisions_per_s']:.0f} agent-decisions/s), pointer {rows[way]['pointer_share']:.0%}"
        )
    ratio = rows["every agent"]["ms_per_decision"] / rows["pointing agents"]["ms_per_decision"]
    share = pointings["pointing agents"] / (flown * args.envs * cfg.n_agents)
    print(f"speed-up {ratio:.2f}x; {share:.1%} of the agent-decisions pointed")
    for env in envs.values():
        env.close()
    print(json.dumps({"envs": args.envs, "decisions": flown, "target": args.target, "ways": rows, "speedup": ratio}))


if __name__ == "__main__":
    main()
