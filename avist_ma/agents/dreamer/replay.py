"""Replay of fixed-length sequences, one stream per row (per agent per env), so a shared model learns from every agent.

Entry t of a stream: the observation o_t, the reward received on arriving at it, ``is_first``
(o_t starts an episode), ``is_last`` / ``is_terminal`` (the episode ended at o_t; terminal: no
value beyond it), and the action taken at o_t (zeros on a last entry). A stream is a ring buffer
of ``capacity // streams`` entries; sequences are drawn uniformly over every window of
``length`` consecutive entries of any stream (they may span episodes: ``is_first`` resets the
model inside a sequence).
"""

from __future__ import annotations

import numpy as np

KEYS = ("obs", "action", "reward", "is_first", "is_last", "is_terminal")


class Replay:
    def __init__(
        self, streams: int, obs_size: int, act_size: int, capacity: int, image_shapes: dict | None = None
    ) -> None:
        if streams < 1:
            raise ValueError(f"replay needs at least one stream, got {streams}")
        self.streams = int(streams)
        self.size = max(1, int(capacity) // self.streams)
        s, c = self.streams, self.size
        self.data = {
            "obs": np.zeros((s, c, obs_size), np.float32),
            "action": np.zeros((s, c, act_size), np.float32),
            "reward": np.zeros((s, c), np.float32),
            "is_first": np.zeros((s, c), bool),
            "is_last": np.zeros((s, c), bool),
            "is_terminal": np.zeros((s, c), bool),
        }
        for name, shape in sorted((image_shapes or {}).items()):  # uint8: a quarter of float32's memory
            self.data[f"image_{name}"] = np.zeros((s, c, *shape), np.uint8)
        if image_shapes:
            self.data["image_valid"] = np.zeros((s, c), bool)
        self.keys = tuple(self.data)
        """What each entry holds: :data:`KEYS`, and with camera images ``image_<group>`` and ``image_valid``."""
        self.count = np.zeros(s, np.int64)
        """Entries ever written to each stream."""

    def add(self, rows: np.ndarray, **entry) -> None:
        """Append one entry to each stream in ``rows`` (values [len(rows), ...])."""
        rows = np.asarray(rows, dtype=np.int64)
        if len(rows) == 0:
            return
        missing = set(self.keys) - set(entry)
        if missing:
            raise ValueError(f"replay entry lacks {sorted(missing)}")
        pos = self.count[rows] % self.size
        for key in self.keys:
            self.data[key][rows, pos] = entry[key]
        self.count[rows] += 1

    def windows(self, length: int) -> np.ndarray:
        """Windows of ``length`` entries available per stream."""
        return np.maximum(np.minimum(self.count, self.size) - length + 1, 0)

    def can_sample(self, length: int) -> bool:
        return bool(self.windows(length).sum() > 0)

    def sample(self, batch: int, length: int, rng: np.random.Generator) -> dict:
        """``batch`` sequences of ``length`` entries, uniform over all windows: dict of [batch, length, ...]."""
        windows = self.windows(length)
        total = int(windows.sum())
        if total == 0:
            raise ValueError(f"replay has no sequence of {length} entries yet (entries per stream: {self.count.max()})")
        pick = rng.integers(0, total, batch)
        bounds = np.cumsum(windows)
        stream = np.searchsorted(bounds, pick, side="right")
        offset = pick - (bounds[stream] - windows[stream])
        oldest = np.maximum(self.count[stream] - self.size, 0)
        index = (oldest[:, None] + offset[:, None] + np.arange(length)[None]) % self.size
        out = {key: self.data[key][stream[:, None], index] for key in self.keys}
        out["is_first"] = out["is_first"].copy()
        out["is_first"][:, 0] = True  # each sequence starts the model from a zero state
        return out

    def __len__(self) -> int:
        return int(np.minimum(self.count, self.size).sum())

    def state_dict(self) -> dict:
        """The filled part of every stream (a fresh replay of millions of entries saves only what it holds)."""
        used = int(min(self.count.max(initial=0), self.size))
        return {"count": self.count.copy(), **{k: v[:, :used].copy() for k, v in self.data.items()}}

    def load_state_dict(self, state: dict) -> None:
        used = state["obs"].shape[1]
        for key in self.keys:
            want = (self.streams, used, *self.data[key].shape[2:])
            if used > self.size or state[key].shape != want:
                raise ValueError(
                    f"replay {key}: checkpoint shape {state[key].shape} does not fit this replay {self.data[key].shape}"
                )
            self.data[key][:, :used] = state[key]
        self.count[...] = state["count"]
