"""DreamerV3 (2024+ revision) in PyTorch: one world model and one actor-critic shared by all agents.

Modules, one job each: ``networks`` (symlog, two-hot, RMSNorm-SiLU MLPs, block linear layers,
distributions), ``world_model`` (encoder, RSSM, decoder, reward and continue heads),
``behavior`` (lambda-returns, percentile return normalization, actor, critic with its slow
copy), ``optim`` (AGC + LaProp), ``replay`` (one stream per agent per env), ``agent`` (batched
acting and the update), ``rows`` (row envs: the batched core or gymnasium envs), ``trainer``
(the loop, logs, checkpoints, ``train`` for the avist_ma tasks, the eval policy).

Where this differs from the published code, and why:
- Replayed sequences start the RSSM from a zero state (marked ``is_first``); the 2024 code can
  also store the acting latents in replay and start from them (``replay_context``). Left out
  to keep replay a plain array store; the 2023 version worked this way.
- Replay samples uniformly over all windows (no recency-weighted or online-queue mixing).
- ``imag_last`` (default 0: imagine from every replayed step, as the method) can restrict
  imagination to the last K steps of each sequence: K / T of the cost, for small CPU budgets.
"""

from avist_ma.agents.dreamer.agent import DreamerAgent
from avist_ma.agents.dreamer.config import PRESETS, DreamerConfig
from avist_ma.agents.dreamer.replay import Replay

__all__ = ["DreamerAgent", "DreamerConfig", "PRESETS", "Replay"]
