"""model.nn.rows: row-wise MLPs, with the leading sizes given or read from the input."""

from __future__ import annotations

import pytest
import torch

from model.nn.embedding import MLP
from model.nn.rows import leading_sizes, on_rows


def test_a_shared_lead_gives_the_same_values_as_each_input_its_own():
    torch.manual_seed(0)
    mlp = MLP((5, 8, 3))
    x, y = torch.randn(2, 4, 6, 5), torch.randn(2, 4, 6, 5)
    lead = leading_sizes(x)
    assert lead.tolist() == [2, 4, 6]
    assert torch.equal(mlp(y, lead), mlp(y)) and mlp(y, lead).shape == (2, 4, 6, 3)
    assert torch.equal(on_rows(torch.relu, x, lead), torch.relu(x))


def test_a_lead_of_another_rank_is_refused_not_reshaped_to_the_wrong_shape():
    x = torch.randn(2, 1, 3, 3, 4)  # (B, 1, A, A, D): a pair tensor broadcast over the modes
    wrong = leading_sizes(torch.zeros(2, 3, 3, 4))  # (B, A, A): the same element count of rows
    with pytest.raises(ValueError, match="lead has 3 sizes for a rank-5 input"):
        on_rows(torch.relu, x, wrong)
