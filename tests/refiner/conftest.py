"""Refiner fixtures: real scenes (tests/conftest.py) as torch inputs with physics-forecaster modes."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from model.data.scene import collate
from model.physics import predict_physics
from model.refiner.train import INPUTS

torch.set_num_threads(1)


def batch_inputs(scenes) -> dict[str, torch.Tensor]:
    """Contract inputs + GT of collated real scenes; modes from the physics forecaster."""
    b = collate(scenes)
    arrays = {**b.as_dict(), "modes": predict_physics(b.hist_xy, b.hist_mask, b.pose)}
    keys = (*INPUTS, "fut_xy", "fut_mask", "scored")
    return {k: torch.from_numpy(np.ascontiguousarray(arrays[k])) for k in keys}


@pytest.fixture(scope="session")
def real_inputs(real_scenes) -> dict[str, torch.Tensor]:
    """Three real scenes (different agent and lane counts, so some are padded)."""
    return batch_inputs(real_scenes[:3])


@pytest.fixture(scope="session")
def inputs_of():
    """Function: list of real scenes -> contract inputs + GT tensors."""
    return batch_inputs
