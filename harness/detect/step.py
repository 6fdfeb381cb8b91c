"""What one detector step gives, the same for the numpy twin and the C core."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class StepResult:
    """One sample's matching, per joint. ``ready``: the window is full and the reference long enough,
    so the costs mean something. ``cells``: DTW cells the C core computed (-1 from the numpy twin);
    ``lever`` and ``scaled`` come from the numpy twin and the C core alike."""
    ready: bool
    cost: np.ndarray
    match_start: np.ndarray
    match_end: np.ndarray
    raw_cost: np.ndarray
    lever: np.ndarray | None = None
    deviation: np.ndarray | None = None
    scaled: np.ndarray | None = None
    cells: int = -1
    force_match: object = None     # lever mode residual, once ready: the task force's Match
    force_estimate: float | None = None     # the task force of the sample (force.estimate)
    force_scaled: float | None = None       # what the force channel matches of it (force.scaled)
