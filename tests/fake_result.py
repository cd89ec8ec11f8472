"""A minimal stand-in for a simulation result, for metric tests with known answers."""

from __future__ import annotations

import numpy as np


class FakeResult:
    """Minimal stand-in for a simulation result: time, channels by name, meta."""

    def __init__(self, time, data, meta):
        self.time = np.asarray(time, dtype=float)
        self._data = {k: np.asarray(v, dtype=float) for k, v in data.items()}
        self.channels = tuple(self._data)
        self.meta = dict(meta)

    def __getitem__(self, name):
        return self._data[name]
