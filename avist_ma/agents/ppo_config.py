"""PPO's agent block (``configs/agent/ppo.yaml``) as rsl-rl-lib takes it: the checked ``train_cfg``, the image actor
where ``env.images`` is on, and the device (``agent.device``, or one GPU per rank with ``agent.distributed``).

Multi-GPU PPO is rsl-rl's own distributed path: ``torchrun --nproc_per_node N -m avist_ma.cli train ...
agent.distributed=true`` starts N ranks, each with its own batch of ``agent.n_envs`` envs on the CPU and its
learner on GPU ``LOCAL_RANK``; rsl-rl broadcasts the parameters at the start and all-reduces the gradients (NCCL).
Rank 0 alone logs and writes the checkpoints; an iteration counts every rank's agent-steps.
"""

from __future__ import annotations

import os

import torch

from avist_ma.agents.training import resolve_device
from avist_ma.envs.config import EnvConfig


def train_cfg_from(agent: dict) -> dict:
    """rsl-rl's ``train_cfg`` from the ``agent`` block of the Hydra config (``configs/agent/ppo.yaml``)."""
    known = {
        "name",
        "num_steps_per_env",
        "save_interval",
        "algorithm",
        "actor",
        "critic",
        "iterations",
        "agent_steps",
        "wall_seconds",
        "device",
        "distributed",
        "n_envs",
        "logger",
        "reward_scale",
        "curriculum_steps",
        "choices_only",
        "teacher",
    }
    unknown = sorted(set(agent) - known)
    if unknown:
        raise ValueError(f"agent: unknown key(s) {[f'agent.{k}' for k in unknown]}; allowed: {sorted(known)}")
    for key in ("num_steps_per_env", "save_interval"):
        if int(agent[key]) != agent[key] or agent[key] < 1:
            raise ValueError(f"agent.{key} must be an integer >= 1, got {agent[key]!r}")
    steps = agent.get("curriculum_steps", 0)
    if steps is None or int(steps) != steps or steps < 0:
        raise ValueError(f"agent.curriculum_steps must be an integer >= 0 (agent-steps; 0 = off), got {steps!r}")
    steps = agent.get("agent_steps")
    if steps is not None and (isinstance(steps, bool) or int(steps) != steps or steps < 1):
        raise ValueError(
            f"agent.agent_steps must be an integer >= 1 or null (then agent.iterations counts), got {steps!r}"
        )
    if not isinstance(agent.get("choices_only", False), bool):
        raise ValueError(f"agent.choices_only must be true or false, got {agent['choices_only']!r}")
    if agent.get("choices_only", False) and agent["algorithm"].get("normalize_advantage_per_mini_batch", False):
        raise ValueError(
            "agent.choices_only=true is invalid with agent.algorithm.normalize_advantage_per_mini_batch=true: "
            "the choices' advantages are normalized over the whole rollout, and a minibatch's own would undo it"
        )
    if not isinstance(agent.get("distributed", False), bool):
        raise ValueError(f"agent.distributed must be true or false, got {agent['distributed']!r}")
    if not agent.get("distributed", False):
        resolve_device(agent.get("device", "auto"))  # a clear error now, naming agent.device
    return {
        "num_steps_per_env": int(agent["num_steps_per_env"]),
        "save_interval": int(agent["save_interval"]),
        "obs_groups": {"actor": ["policy"], "critic": ["critic"]},
        "algorithm": {"class_name": "PPO", **dict(agent["algorithm"])},
        "actor": actor_cfg(dict(agent["actor"])),
        "critic": {"class_name": "MLPModel", **dict(agent["critic"])},
        "logger": agent.get("logger", "tensorboard"),
    }


RNN_KEYS = ("rnn_type", "rnn_hidden_dim", "rnn_num_layers")
RECURRENT_CNN = "avist_ma.agents.recurrent_cnn:RecurrentCNNModel"
CELLS = "avist_ma.agents.cell_distribution:CellDistribution"
SPATIAL_CNN = "avist_ma.agents.spatial_cnn:SpatialCNNModel"


def actor_cfg(actor: dict) -> dict:
    """The actor's rsl-rl model: an MLP, or with ``agent.actor.rnn_type`` (gru | lstm) rsl-rl's ``RNNModel``, whose
    GRU or LSTM carries memory from one step to the next (``rnn_hidden_dim`` wide, ``rnn_num_layers`` deep). With
    ``agent.actor.cells`` its actions are drawn over a grid of cells of the action box instead of from a Gaussian
    (:class:`~avist_ma.agents.cell_distribution.CellDistribution`)."""
    actor = with_cells(actor)
    rnn_type = actor.get("rnn_type")
    spatial = actor.get("spatial_head", False)
    if not isinstance(spatial, bool):
        raise ValueError(f"agent.actor.spatial_head must be true or false, got {spatial!r}")
    if spatial and ("distribution_cfg" not in actor or actor["distribution_cfg"]["class_name"] != CELLS):
        raise ValueError("agent.actor.spatial_head=true needs agent.actor.cells (the cells its image logits fill)")
    if spatial and rnn_type is not None:
        raise ValueError("agent.actor.spatial_head=true has no recurrent form: set agent.actor.rnn_type=null")
    if rnn_type is None:
        return {"class_name": "MLPModel", **{k: v for k, v in actor.items() if k not in RNN_KEYS}}
    if rnn_type not in ("gru", "lstm"):
        raise ValueError(f"agent.actor.rnn_type must be gru, lstm or null (no memory), got {rnn_type!r}")
    for key in ("rnn_hidden_dim", "rnn_num_layers"):
        value = actor.get(key, 1)
        if isinstance(value, bool) or int(value) != value or value < 1:
            raise ValueError(f"agent.actor.{key} must be an integer >= 1, got {value!r}")
    return {"class_name": "RNNModel", **actor}


def with_cells(actor: dict) -> dict:
    """``agent.actor.cells`` (one count per action dimension, or null) as rsl-rl's ``distribution_cfg``."""
    actor = dict(actor)
    cells = actor.pop("cells", None)
    if cells is None:
        return actor
    if isinstance(cells, (str, bytes)) or not hasattr(cells, "__len__") or len(cells) == 0:
        raise ValueError(
            f"agent.actor.cells must be a list of cell counts, one per action dimension, or null; got {cells!r}"
        )
    if any(isinstance(c, bool) or not isinstance(c, int) or c < 1 for c in cells):
        raise ValueError(
            f"agent.actor.cells must hold integers >= 1 (cells along each action dimension), got {list(cells)!r}"
        )
    actor["distribution_cfg"] = {"class_name": CELLS, "cells": [int(c) for c in cells]}
    return actor


CAMERA_CNN = {"output_channels": [16, 32], "kernel_size": [5, 3], "stride": [2, 2], "activation": "elu"}
"""The actor's CNN for each image group (rsl-rl's ``CNN``) unless ``agent.actor.cnn_cfg`` gives one: two strided
convolutions, 32 x 32 -> 14 x 14 -> 6 x 6, flattened into the MLP beside the state vector."""


def with_images(train_cfg: dict, env_config: EnvConfig) -> dict:
    """Where ``env.images`` is on, the actor reads its image groups through rsl-rl's ``CNNModel``, or with
    ``agent.actor.rnn_type`` through :class:`~avist_ma.agents.recurrent_cnn.RecurrentCNNModel` (the same CNNs with a
    GRU or LSTM after them). The critic stays an MLP on the state: it is not deployed."""
    actor = dict(train_cfg["actor"])
    spatial = actor.pop("spatial_head", False)
    panorama = env_config.images.field == "sphere" and env_config.inspector.look_field == "sphere"
    if spatial and not (env_config.images.ray_channels and panorama):
        raise ValueError(
            "agent.actor.spatial_head=true reads the panorama: it needs env.images' ray channels with "
            "env.images.field=sphere (and env.inspector.look_field=sphere, whose actions the panorama's pixels are)"
        )
    if not env_config.images.enabled:
        return {**train_cfg, "actor": actor}
    groups = (["camera"] if env_config.images.ray_channels else []) + (
        ["rgb"] if "rgb" in env_config.images.channels else []
    )
    actor["cnn_cfg"] = dict(actor.get("cnn_cfg") or CAMERA_CNN)
    model = SPATIAL_CNN if spatial else RECURRENT_CNN if actor["class_name"] == "RNNModel" else "CNNModel"
    return {
        **train_cfg,
        "obs_groups": {**train_cfg["obs_groups"], "actor": ["policy", *groups]},
        "actor": {**actor, "class_name": model},
    }


def ppo_device(agent: dict) -> tuple[torch.device, int, int]:
    """(device, rank, world size): ``agent.device``, or with ``agent.distributed`` the GPU of this torchrun rank
    (rsl-rl's multi-GPU path: ``torchrun --nproc_per_node N avist-ma train ... agent.distributed=true``)."""
    if not agent.get("distributed", False):
        return resolve_device(agent.get("device", "auto")), 0, 1
    if "LOCAL_RANK" not in os.environ or "WORLD_SIZE" not in os.environ:
        raise ValueError(
            "agent.distributed=true: start the run with torchrun (torchrun --nproc_per_node N -m avist_ma.cli train "
            "... agent.distributed=true), which sets LOCAL_RANK and WORLD_SIZE"
        )
    if not torch.cuda.is_available():
        raise ValueError(
            "agent.distributed=true: rsl-rl's multi-GPU training needs CUDA (NCCL); torch sees no GPU here"
        )
    rank, world = int(os.environ["LOCAL_RANK"]), int(os.environ["WORLD_SIZE"])
    return resolve_device(f"cuda:{rank}", "agent.distributed"), int(os.environ.get("RANK", rank)), world
