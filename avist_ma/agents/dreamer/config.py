"""DreamerV3 settings: the 2024+ defaults of the method, with model-size presets (``configs/agent/dreamer.yaml``)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

PRESETS = {
    # size: (deter, hidden, classes, units); stoch is 32 in every preset
    "1m": (512, 64, 4, 64),
    "12m": (2048, 256, 16, 256),
    "25m": (3072, 384, 24, 384),
    "50m": (4096, 512, 32, 512),
}

ACTOR_GRADS = ("reinforce", "backprop")

LOSS_SCALES = {"rec": 1.0, "rew": 1.0, "con": 1.0, "dyn": 1.0, "rep": 0.1, "policy": 1.0, "value": 1.0, "repval": 0.3}


@dataclass(frozen=True)
class DreamerConfig:
    """Every knob of the learner. ``deter``/``hidden``/``classes``/``units`` left at None come from ``size``."""

    size: str = "1m"
    deter: int | None = None
    hidden: int | None = None
    classes: int | None = None
    units: int | None = None
    stoch: int = 32
    blocks: int = 8
    """Blocks of the block GRU (deter must divide by it)."""
    unimix: float = 0.01
    free_nats: float = 1.0
    cnn_depth: int = 16
    """Channels of the image encoder's first convolution, doubled at each halving (camera images only; DreamerV3's
    smallest model has 32)."""
    enc_layers: int = 3
    dec_layers: int = 3
    head_layers: int = 1
    """Hidden layers of the reward and continue heads."""
    ac_layers: int = 3
    """Hidden layers of the actor and the critic."""
    imag_layers: int = 2
    """Hidden layers of the prior (the posterior and dynamics-input layers are single)."""
    bins: int = 255
    minstd: float = 0.1
    maxstd: float = 1.0
    actor_outscale: float = 0.01

    batch_size: int = 16
    batch_length: int = 64
    train_ratio: float = 32.0
    """Replayed steps per env step (per agent-step: every agent's stream counts). With action
    repeat k a replayed step spans k agent-steps, and the updates per agent-step stay the same."""
    action_repeat: int = 1
    """Control steps each action is held for (rewards summed): the policy, the replay and the
    imagination then step k control steps at a time (the method uses 2 on DMC, 4 on Atari)."""
    imag_horizon: int = 15
    imag_last: int = 0
    """Imagine from the last K steps of each replayed sequence; 0 = from every step (the method's default)."""
    horizon: float = 333.0
    """Discount gamma = 1 - 1 / horizon."""
    lam: float = 0.95
    actent: float = 3.0e-4
    actor_grad: str = "reinforce"
    """The actor's gradient: ``reinforce`` (the 2024+ method: log-probability times the normalized
    advantage) or ``backprop`` (the 2023 method's choice for continuous actions: minus the normalized
    imagined return, differentiated through the frozen world model and critic into the actions)."""
    slow_rate: float = 0.02
    slowreg: float = 1.0
    retnorm_rate: float = 0.01
    retnorm_limit: float = 1.0
    retnorm_low: float = 5.0
    retnorm_high: float = 95.0
    loss_scales: dict = field(default_factory=lambda: dict(LOSS_SCALES))

    lr: float = 4.0e-5
    ac_lr: float | None = None
    """Learning rate of the actor and critic; None: ``lr`` (the 2024+ method's one rate for all). The
    2023 method gave them 3e-5 against the world model's 1e-4: a world model sped up for a small
    budget need not drag the actor along, which otherwise chases its early errors."""
    agc: float = 0.3
    eps: float = 1.0e-20
    beta1: float = 0.9
    beta2: float = 0.999
    warmup: int = 1000

    replay_capacity: int = 5_000_000
    """Entries kept over all streams (oldest dropped first)."""
    train_start: int = 0
    """Agent-steps collected before the first update (at least one full sequence is always needed)."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):  # YAML 1.1 reads 1e-3 (no dot) as a string
            value = getattr(self, f.name)
            if f.type in ("float", "float | None") and isinstance(value, str):
                try:
                    object.__setattr__(self, f.name, float(value))
                except ValueError:
                    raise ValueError(f"agent.{f.name} must be a number, got {value!r}") from None
        if self.size not in PRESETS:
            raise ValueError(f"agent.size={self.size!r} is unknown; allowed: {sorted(PRESETS)}")
        for name, value in zip(("deter", "hidden", "classes", "units"), PRESETS[self.size]):
            if getattr(self, name) is None:
                object.__setattr__(self, name, value)
        positive_ints = (
            "deter",
            "hidden",
            "classes",
            "units",
            "stoch",
            "blocks",
            "bins",
            "batch_size",
            "batch_length",
            "imag_horizon",
            "replay_capacity",
            "action_repeat",
            "cnn_depth",
        )
        for name in positive_ints:
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise ValueError(f"agent.{name} must be an integer >= 1, got {v!r}")
        for name in (
            "enc_layers",
            "dec_layers",
            "head_layers",
            "ac_layers",
            "imag_layers",
            "imag_last",
            "warmup",
            "train_start",
        ):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 0:
                raise ValueError(f"agent.{name} must be an integer >= 0, got {v!r}")
        if self.actor_grad not in ACTOR_GRADS:
            raise ValueError(f"agent.actor_grad={self.actor_grad!r} is unknown; allowed: {list(ACTOR_GRADS)}")
        if self.deter % self.blocks:
            raise ValueError(f"agent.deter={self.deter} must divide by agent.blocks={self.blocks}")
        if self.bins % 2 == 0 or self.bins < 3:
            raise ValueError(f"agent.bins must be odd and >= 3, got {self.bins}")
        if self.batch_length < 2:
            raise ValueError(f"agent.batch_length must be >= 2, got {self.batch_length}")
        if self.imag_last > self.batch_length:
            raise ValueError(f"agent.imag_last={self.imag_last} exceeds agent.batch_length={self.batch_length}")
        for name in ("train_ratio", "lr", "horizon") + (("ac_lr",) if self.ac_lr is not None else ()):
            if not getattr(self, name) > 0:
                raise ValueError(f"agent.{name} must be > 0, got {getattr(self, name)!r}")
        if self.horizon < 1:
            raise ValueError(f"agent.horizon must be >= 1 (gamma = 1 - 1/horizon), got {self.horizon}")
        for name in ("unimix", "lam", "slow_rate", "retnorm_rate", "beta1", "beta2"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"agent.{name} must be in [0, 1], got {getattr(self, name)!r}")
        if not 0 < self.minstd <= self.maxstd:
            raise ValueError(
                f"agent.minstd and agent.maxstd must satisfy 0 < minstd <= maxstd, got {self.minstd}, {self.maxstd}"
            )
        if not 0 <= self.retnorm_low < self.retnorm_high <= 100:
            raise ValueError(
                f"agent.retnorm_low/high must satisfy 0 <= low < high <= 100, got {self.retnorm_low}, "
                f"{self.retnorm_high}"
            )
        unknown = sorted(set(self.loss_scales) - set(LOSS_SCALES))
        if unknown:
            raise ValueError(f"agent.loss_scales: unknown key(s) {unknown}; allowed: {sorted(LOSS_SCALES)}")
        object.__setattr__(self, "loss_scales", {**LOSS_SCALES, **{k: float(v) for k, v in self.loss_scales.items()}})

    @property
    def gamma(self) -> float:
        return 1.0 - 1.0 / self.horizon

    @property
    def feat_size(self) -> int:
        return self.deter + self.stoch * self.classes

    @classmethod
    def from_dict(cls, data: dict) -> DreamerConfig:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"agent: unknown key(s) {[f'agent.{k}' for k in unknown]}; allowed: {sorted(names)}")
        return cls(**data)
