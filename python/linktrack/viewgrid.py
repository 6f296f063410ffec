"""The viewpoint grid's index rule, as core/include/linktrack/viewpoints.h states it (ViewpointGrid::index):
hypothesis (a, b), a in [-A, A], b in [-B, B], has index (a+A)(2B+1) + (b+B); the centre (0, 0) is the
prediction itself. Every Python module that indexes a grid goes through these."""
from __future__ import annotations

import numpy as np


def grid_size(A: int, B: int) -> int:
    """The number of hypotheses of a (2A+1) x (2B+1) grid."""
    return (2 * A + 1) * (2 * B + 1)


def grid_ab(A: int, B: int) -> np.ndarray:
    """(N, 2) int: the (a, b) of each hypothesis index h = (a+A)(2B+1) + (b+B)."""
    h = np.arange(grid_size(A, B))
    return np.stack([h // (2 * B + 1) - A, h % (2 * B + 1) - B], 1)


def grid_index(a: int, b: int, A: int, B: int) -> int:
    """Hypothesis index of grid cell (a, b); ValueError outside the grid."""
    if not (-A <= a <= A and -B <= b <= B):
        raise ValueError(f"grid cell ({a}, {b}) is outside the grid a in [-{A}, {A}], b in [-{B}, {B}]")
    return (a + A) * (2 * B + 1) + (b + B)
