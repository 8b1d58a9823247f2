"""PPO on ``track`` with random velocity goals (the generalist regime) for a fixed wall-clock budget,
then evaluated on the capsule trajectory (L = 10 m, r = 2 m, 0.25 m/s) beside the classical controller.

    python benchmarks/learn_track.py [--minutes 25] [--out runs/learn_track] [--seed 0] [--export FILE]

With ``--export`` the trained actor is also written as a TorchScript pilot (the inspector's
``env.inspector.pilot``); the pilot shipped in ``avist_ma/pilots/`` came from this script.

The PPO config is ``configs/agent/ppo.yaml`` as it is (the baseline of later comparisons, with
its goal-speed and spawn-attitude curriculum); the env departs from the reference task in three
stated ways: it adds the goal's velocity to the paper's 23-value observation
(``env.observe_goal_velocity``), since the MLP policy has no memory; a cost of 1 per (rad/s)^2
of body rate (``env.reward.angular_rate=-1``), without which PPO learns to tumble, pointing each
thruster in turn; an attitude cost of 4 x (1 - cos theta) / 2 at any distance
(``env.reward.attitude=-4``), since the reference's orientation term counts only within about
0.1 m of the goal and a policy that tracks at 0.3-0.4 m then never learns the attitude (two seeds
in three did not); both reference weights are 0. And each episode's random-walk speed is scaled
by U(0, 1) (``env.walk_speed_spread=1``): the reference walk keeps every goal near 0.55 m/s, and
a policy trained on it alone flew 0.25-0.46 m ahead of slower goals (the capsule's 0.25 m/s). Both
policies fly the same seeded capsule episodes (4 envs x the mixed 1U/3U/6U/12U team, 60 s each);
errors are means over all agents after the 20 s spawn transient. Writes the training curve
(``training_curve.png``) and both eval reports under ``--out``. The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from avist_ma.agents.ppo import export_policy, load_policy, read_checkpoint, train
from avist_ma.envs.config_io import env_config_from_dict
from avist_ma.envs.factory import load_config
from avist_ma.eval import evaluate, make_policy
from avist_ma.eval.report import plot_training_curve

sys.path.insert(0, str(Path(__file__).parent))
from common import PILOT_TASK  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=25.0, help="training budget, wall-clock minutes")
    parser.add_argument("--out", default="runs/learn_track")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--eval-envs", type=int, default=4)
    parser.add_argument(
        "--export",
        default=None,
        metavar="FILE",
        help="also write the trained actor as a TorchScript pilot here (avist_ma/pilots/track_ppo.pt ships one)",
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a config override, e.g. env.observe_goal_velocity=true (repeatable; state it with the figures)",
    )
    args = parser.parse_args()
    out = Path(args.out)
    # a memoryless MLP cannot infer a moving goal's velocity from one frame: it observes it; a
    # small cost on body rates keeps PPO from learning to tumble; an attitude cost at any
    # distance gives the attitude a signal before the agent is within the orientation term's
    # ~0.1 m; and episodes at spread walk speeds show it the slow goals it is evaluated on
    cfg = load_config(["task=track", "agent=ppo", *PILOT_TASK, *args.set])
    env_cfg = env_config_from_dict(cfg["env"])
    assert env_cfg.resolved_goal == "random_walk"

    t0 = time.perf_counter()
    ckpt = train(env_cfg, cfg["agent"], out / "ppo", seed=args.seed, iterations=10**9, wall_seconds=args.minutes * 60.0)
    wall = time.perf_counter() - t0
    history = read_checkpoint(ckpt)["infos"]["history"]
    plot_training_curve(history, out / "training_curve.png")

    from dataclasses import replace

    capsule = replace(env_cfg, goal="capsule", goal_speed=0.25)
    ppo = evaluate(capsule, load_policy(ckpt), out / "eval_ppo", n_envs=args.eval_envs, seed=1000 + args.seed)
    ctrl = evaluate(
        capsule, make_policy("controller"), out / "eval_controller", n_envs=args.eval_envs, seed=1000 + args.seed
    )
    for name, m in (("ppo", ppo), ("controller", ctrl)):
        print(
            f"{name:>10}: position error settled {m['position_error_settled_mean_m']['mean']:.3f} m (whole episode "
            f"{m['position_error_mean_m']['mean']:.3f}), orientation error settled "
            f"{m['orientation_error_settled_mean_deg']['mean']:.1f} deg "
            f"(whole {m['orientation_error_mean_deg']['mean']:.1f}), delta-v {m['delta_v_m_s']['mean']:.2f} m/s"
        )
    if args.export:
        import shutil
        import tempfile

        with tempfile.TemporaryDirectory() as tmp:
            shutil.move(str(export_policy(ckpt, tmp, "jit")), args.export)
        print(f"pilot written to {args.export}")
    print(
        f"trained {history[-1]['iteration']} iterations, {history[-1]['agent_steps']:,} agent-steps in {wall:.0f} s; "
        f"curve {out / 'training_curve.png'}"
    )
    print(
        json.dumps(
            {
                "algo": "ppo",
                "agent_steps": history[-1]["agent_steps"],
                "wall_s": round(wall, 1),
                "pos_err_m": round(ppo["position_error_settled_mean_m"]["mean"], 4),
                "ori_err_deg": round(ppo["orientation_error_settled_mean_deg"]["mean"], 3),
                "controller_pos_err_m": round(ctrl["position_error_settled_mean_m"]["mean"], 4),
                "controller_ori_err_deg": round(ctrl["orientation_error_settled_mean_deg"]["mean"], 3),
            }
        )
    )


if __name__ == "__main__":
    main()
