"""masked_softmax: the softmax of the valid entries, zeros elsewhere, and no subnormal intermediate values."""

from __future__ import annotations

import numpy as np
import torch

from model.nn.attention import SOFTMAX_FLOOR, floored_logits, masked_softmax

TINY = np.finfo(np.float32).tiny  # smallest normal float32


def _reference(logits: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Row-wise softmax over the valid entries in float64, zeros elsewhere."""
    out = np.zeros_like(logits, dtype=np.float64)
    for r in range(logits.shape[0]):
        v = mask[r]
        if v.any():
            e = np.exp(logits[r, v] - logits[r, v].max())
            out[r, v] = e / e.sum()
    return out


def test_masked_softmax_is_the_softmax_of_the_valid_entries():
    g = torch.Generator().manual_seed(0)
    logits = torch.randn(64, 12, generator=g) * 4
    mask = torch.rand(64, 12, generator=g) > 0.5
    mask[3] = False  # a row with no valid entry
    logits[5, :6] = torch.tensor([30.0, -40.0, -90.0, -150.0, 2.0, -1e4])  # entries far below the row maximum
    mask[5, :6] = True
    got = masked_softmax(logits, mask).double().numpy()
    want = _reference(logits.double().numpy(), mask.numpy())
    np.testing.assert_allclose(got, want, atol=1e-7, rtol=1e-6)
    assert (got[~mask.numpy()] == 0).all() and (got[3] == 0).all()
    assert np.isfinite(got).all()


def test_exponentials_of_the_floored_logits_never_underflow_to_subnormals():
    """exp(-1e9 - max) of a masked entry passes through the subnormal range, where x86 float arithmetic is
    several times slower (onnxruntime's Softmax): the floor keeps every exponential a normal float."""
    logits = torch.tensor([[3.0, -80.0, -95.0, -200.0, 0.5], [-1e4, -1e4 - 60.0, 0.0, 0.0, 0.0]])
    mask = torch.tensor([[True, True, True, False, False], [True, True, False, False, False]])
    f = floored_logits(logits, mask)
    e = torch.exp(f - f.amax(-1, keepdim=True)).numpy()
    assert (e >= TINY).all() and np.isclose(e.min(), np.exp(-SOFTMAX_FLOOR), rtol=1e-5)
    unfloored = torch.exp(logits.masked_fill(~mask, -1e9) - logits.masked_fill(~mask, -1e9).amax(-1, keepdim=True))
    assert ((unfloored.numpy() > 0) & (unfloored.numpy() < TINY)).any()  # what the floor prevents


def test_pair_terms_fold_the_pair_mlps_last_linear_with_the_same_values_and_gradients():
    """EdgeBiasSelfAttention.pair_terms(h, after=mlp.last) = pair_terms(mlp(x)) with h = mlp.hidden(x): the
    refiner's T-T edge MLP ends in a plain Linear, folded into the pair projection (one product fewer per pair)."""
    from model.nn.attention import EdgeBiasSelfAttention
    from model.nn.embedding import MLP

    torch.manual_seed(0)
    mlp, attn = MLP((11, 64, 64, 64)), EdgeBiasSelfAttention(64, 8)
    x = torch.randn(2, 6, 5, 5, 11) * 3.0
    hidden = mlp.hidden(x)
    assert hidden.shape == (2, 6, 5, 5, 64) and mlp.last is mlp[-1]
    folded, plain = attn.pair_terms(hidden, after=mlp.last), attn.pair_terms(mlp(x))
    assert folded[0].shape == (2, 6, 8, 5, 5) and folded[1].shape == (2, 6, 5, 5, 64)
    for a, b in zip(folded, plain, strict=True):
        torch.testing.assert_close(a, b, atol=2e-5, rtol=1e-5)
    params = (mlp.last.weight, mlp.last.bias, attn.pair.weight, attn.pair.bias, mlp[0].weight)
    g_folded = torch.autograd.grad(sum(t.square().sum() for t in folded), params)
    g_plain = torch.autograd.grad(sum(t.square().sum() for t in plain), params)
    for a, b in zip(g_folded, g_plain, strict=True):
        torch.testing.assert_close(a, b, atol=1e-3, rtol=1e-4)
