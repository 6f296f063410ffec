"""Fixtures shared by the Python tests."""
from __future__ import annotations

import os
import struct

import numpy as np
import pytest

REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
SHARED = os.environ.get("LINKTRACK_SHARED", os.path.join(REPO, "..", "shared"))
SAMPLE = os.path.join(SHARED, "data", "sample-snake8")


@pytest.fixture
def sample_dir() -> str:
    if not os.path.isfile(os.path.join(SAMPLE, "sequence.json")):
        pytest.skip("../shared is absent: the sample sequence cannot be checked")
    return SAMPLE


def cube_corners(size: float = 1.0) -> np.ndarray:
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], float)
    f = [[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
         [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]]
    return (v[np.array(f)] * size).reshape(-1, 3)


def binary_stl(corners: np.ndarray) -> bytes:
    n = len(corners) // 3
    out = bytearray(80) + struct.pack("<I", n)
    for i in range(n):
        out += struct.pack("<3f", 0, 0, 0) + struct.pack("<9f", *corners[3 * i:3 * i + 3].ravel()) + b"\0\0"
    return bytes(out)


@pytest.fixture
def rng() -> np.random.Generator:
    seed = int(os.environ.get("LINKTRACK_TEST_SEED", np.random.SeedSequence().entropy % (2**32)))
    print(f"LINKTRACK_TEST_SEED={seed}")
    return np.random.default_rng(seed)
