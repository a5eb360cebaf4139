"""The replay buffer of the off-policy trainers (SAC: drl_nsuo/ipaprec, TD3: e2e).

Transitions live in one preallocated float32 torch tensor, a row each: (obs, act, rew, next_obs, x),
``x`` the done flag (SAC) or the bootstrap discount (TD3's n-step returns). A batch is one
index_select of rows drawn uniformly by ``rng`` (``rng.integers(0, len, n)``: the same draws as the
numpy buffers it replaced), its parts views of it. torch is imported when a buffer is built.
"""

from __future__ import annotations

import numpy as np


class ReplayBuffer:
    def __init__(self, size: int, obs_dim: int, act_dim: int, rng: np.random.Generator):
        import torch

        self.torch = torch
        self.data = torch.zeros((size, 2 * obs_dim + act_dim + 2), dtype=torch.float32)
        o, a = obs_dim, act_dim
        self.cols = (slice(0, o), slice(o, o + a), o + a, slice(o + a + 1, 2 * o + a + 1), 2 * o + a + 1)
        self.size, self.ptr, self.full, self.rng = size, 0, False, rng
        self._row = np.zeros((0, self.data.shape[1]), np.float32)

    def add(self, obs, act, rew, next_obs, x):
        """Add ``len(obs)`` transitions (arrays with a leading dimension), oldest overwritten when full."""
        n = len(obs)
        if self._row.shape[0] != n:
            self._row = np.zeros((n, self.data.shape[1]), np.float32)
        row = self._row  # the n rows assembled in numpy, then copied in at most two slices
        for col, v in zip(self.cols, (obs, act, rew, next_obs, x)):
            row[:, col] = v
        rows = self.torch.from_numpy(row)
        p = self.ptr
        k = min(n, self.size - p)
        self.data[p : p + k] = rows[:k]
        if k < n:
            self.data[: n - k] = rows[k:]
        self.ptr = (p + n) % self.size
        self.full = self.full or p + n >= self.size

    def __len__(self):
        return self.size if self.full else self.ptr

    def sample(self, n: int):
        """(obs, act, rew, next_obs, x) of ``n`` rows drawn with replacement: views of one gathered tensor."""
        idx = self.torch.from_numpy(self.rng.integers(0, len(self), n))
        batch = self.data.index_select(0, idx)
        return tuple(batch[:, c] for c in self.cols)
