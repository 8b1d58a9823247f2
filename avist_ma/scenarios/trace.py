"""Golden traces: one 64-bit hash per step per agent of the state stream, plus key metrics.

The hash covers the exact float64 bytes of position, attitude, linear and angular velocity
(after each step; step 0 is the initial state) and of the applied thrust (steps 1..T), so a
run repeats its trace only if it repeats bit for bit.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from avist_ma.cache import atomic_write

TRACE_FORMAT = 1


@dataclass
class Trace:
    hashes: np.ndarray
    """[T + 1, K] uint64."""
    metrics: dict = field(default_factory=dict)

    def save(self, path: str | Path) -> Path:
        path = Path(path)

        def write(fh):
            np.savez_compressed(fh, hashes=self.hashes, metrics=json.dumps(self.metrics), format=TRACE_FORMAT)

        atomic_write(path, write)
        return path

    @classmethod
    def load(cls, path: str | Path) -> Trace:
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no golden trace at {path} (record one with --record)")
        with np.load(path) as data:
            if int(data["format"]) != TRACE_FORMAT:
                raise ValueError(f"{path}: trace format {int(data['format'])}, expected {TRACE_FORMAT}")
            return cls(data["hashes"], json.loads(str(data["metrics"])))


def _digest(*arrays: np.ndarray) -> int:
    h = hashlib.blake2b(digest_size=8)
    for a in arrays:
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return int.from_bytes(h.digest(), "little")


def trace_of(traj, metrics: dict | None = None, env: int = 0) -> Trace:
    t1, k = traj.position.shape[0], traj.position.shape[2]
    hashes = np.zeros((t1, k), dtype=np.uint64)
    zero = np.zeros(traj.thrust_fraction.shape[-1])
    for t in range(t1):
        for j in range(k):
            u = traj.thrust_fraction[t - 1, env, j] if t > 0 else zero
            hashes[t, j] = _digest(
                traj.position[t, env, j],
                traj.quaternion[t, env, j],
                traj.velocity[t, env, j],
                traj.angular_velocity[t, env, j],
                u,
            )
    return Trace(hashes, dict(metrics or {}))


def compare_traces(golden: Trace, run: Trace, dt: float, morphologies: list[str] | None = None) -> str:
    """'' when identical; else where the run first diverges (step, time, agent)."""
    g, r = golden.hashes, run.hashes
    if g.shape[1] != r.shape[1]:
        return f"the golden trace has {g.shape[1]} agents, this run {r.shape[1]}"
    n = min(len(g), len(r))
    diff = np.argwhere(g[:n] != r[:n])
    if len(diff):
        step, agent = (int(v) for v in diff[0])
        name = f" ({morphologies[agent]})" if morphologies else ""
        others = sorted({int(a) for s, a in diff if s == step} - {agent})
        also = f"; at that step also agent(s) {others}" if others else ""
        return (
            f"diverges from the golden trace at step {step} (t = {step * dt:.1f} s), first in agent {agent}{name}{also}"
        )
    if len(g) != len(r):
        return f"identical for {n} steps, but the golden trace has {len(g) - 1} steps and this run {len(r) - 1}"
    return ""
