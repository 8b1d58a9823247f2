"""How fast the camera images are: the ray channels, RGB, and the decision level with images on and off.

    python benchmarks/camera_throughput.py [--target gateway] [--envs 64] [--agents 4] [--decision-envs 16]

Around the target, ``--envs`` x ``--agents`` crafts on their spawn orbits (``task=inspect``): the ray channels
(depth + seen + segmentation, 32 x 32, one ray a pixel) and RGB (64 x 64, MuJoCo's offscreen renderer through
``MUJOCO_GL=egl``) are each taken for every camera, best of 3 rounds of 3 updates. Then the decision level
(``experiment=inspector`` with ``target_mix=[]``, ``--decision-envs`` envs, greedy actions) steps ``--decisions``
decisions with images off, with the ray channels and with all four channels, interleaved, after one untimed
decision each. Prints images per second, rays per second and the decision level's ratios side by side. The
last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from common import composed  # noqa: E402

from avist_ma.envs.factory import build_core  # noqa: E402
from avist_ma.eval.policies import make_policy, policy_actions  # noqa: E402

RAYS = ("depth", "seen", "segmentation")


def best_rate(update, count: int, rounds: int = 3, repeats: int = 3) -> float:
    """Best of ``rounds`` of ``repeats`` calls: items per second."""
    best = 0.0
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(repeats):
            update()
        best = max(best, count * repeats / (time.perf_counter() - t0))
    return best


def image_rates(target: str, n_envs: int, n_agents: int) -> dict:
    cfg, _ = composed(["task=inspect", f"target={target}", f"env.n_agents={n_agents}"])
    out = {}
    for name, channels in (("rays", RAYS), ("rgb", ("rgb",))):
        env = build_core(replace(cfg, images=replace(cfg.images, channels=channels)), n_envs=n_envs, seed=0)
        env.step(env.world.thrust_fraction * 0.0)  # one step, so that some faces are seen
        out[name] = best_rate(lambda env=env: env.images.update(env), n_envs * n_agents)
        env.close()
    out["rays_per_s"] = out["rays"] * cfg.images.size**2
    return out


def decision_rates(target: str, n_envs: int, decisions: int = 5) -> dict:
    cfg, _ = composed(["experiment=inspector", f"target={target}", "env.target_mix=[]"])
    envs = {
        "off": build_core(cfg, n_envs=n_envs, seed=0),
        "rays": build_core(replace(cfg, images=replace(cfg.images, channels=RAYS)), n_envs=n_envs, seed=0),
        "all": build_core(replace(cfg, images=replace(cfg.images, channels=(*RAYS, "rgb"))), n_envs=n_envs, seed=0),
    }
    policy = make_policy("greedy")
    seconds = dict.fromkeys(envs, 0.0)
    obs = {k: env.observe() for k, env in envs.items()}
    for key, env in envs.items():  # a first decision each, untimed (numba kernels compile on first use)
        obs[key] = env.step(policy_actions(policy, env, obs[key])).observation
    for _ in range(decisions):  # interleaved, so that a noisy spell of the machine falls on each
        for key, env in envs.items():
            action = policy_actions(policy, env, obs[key])
            t0 = time.perf_counter()
            obs[key] = env.step(action).observation
            seconds[key] += time.perf_counter() - t0
    for env in envs.values():
        env.close()
    return {key: decisions / s for key, s in seconds.items()}


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--target", default="gateway")
    parser.add_argument("--envs", type=int, default=64)
    parser.add_argument("--agents", type=int, default=4)
    parser.add_argument("--decision-envs", type=int, default=16)
    parser.add_argument("--decisions", type=int, default=10)
    args = parser.parse_args(argv)
    images = image_rates(args.target, args.envs, args.agents)
    decisions = decision_rates(args.target, args.decision_envs, args.decisions)
    result = {
        "target": args.target,
        "cameras": args.envs * args.agents,
        "ray_images_per_s": round(images["rays"]),
        "rays_per_s": round(images["rays_per_s"]),
        "rgb_images_per_s": round(images["rgb"]),
        "decisions_per_s": {k: round(v, 3) for k, v in decisions.items()},
        "decision_ratio_rays": round(decisions["rays"] / decisions["off"], 3),
        "decision_ratio_all": round(decisions["all"] / decisions["off"], 3),
    }
    print(
        f"{args.target}, {result['cameras']} cameras: depth + seen + segmentation 32 x 32 "
        f"{images['rays']:,.0f} images/s ({images['rays_per_s'] / 1e6:.1f}M rays/s); RGB 64 x 64 "
        f"{images['rgb']:,.0f} images/s"
    )
    print(
        f"decision level, {args.decision_envs} envs: {decisions['off']:.2f} decisions/s without images, "
        f"{decisions['rays']:.2f} with the ray channels ({result['decision_ratio_rays']:.2f}x), "
        f"{decisions['all']:.2f} with all four ({result['decision_ratio_all']:.2f}x)"
    )
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
