"""The SVDRNN's batched SVD: the eigh fast path equals LAPACK's SVD, and falls back to it."""

import pytest
import torch
from torch.autograd import gradcheck

from robopain.cells import svdrnn
from robopain.cells.svdrnn import square_svd


def _recurrent_term(u, s, v, weights):
    """``U diag(w) V^T``: what the cell reads from an SVD; invariant to paired sign flips."""
    return (u * weights.unsqueeze(-2)) @ v.mT, s


def _well_conditioned(batch=16, m=6, dtype=torch.float32):
    q1 = torch.linalg.qr(torch.randn(batch, m, m, dtype=dtype)).Q
    q2 = torch.linalg.qr(torch.randn(batch, m, m, dtype=dtype)).Q
    s = torch.linspace(2.0, 0.5, m, dtype=dtype)  # condition number 4, distinct values
    return (q1 * s) @ q2.mT


def test_the_fast_path_equals_lapack_svd(monkeypatch):
    torch.manual_seed(0)
    c = _well_conditioned()
    calls = []
    monkeypatch.setattr(svdrnn.torch.linalg, "svd", lambda *a, **k: calls.append(1) or torch.linalg.svd(*a, **k))
    u, s, v = square_svd(c)
    assert not calls  # the eigh path served this batch
    monkeypatch.undo()
    reference_u, reference_s, reference_vh = torch.linalg.svd(c)
    weights = torch.rand(c.shape[:-1])
    torch.testing.assert_close(
        _recurrent_term(u, s, v, weights), _recurrent_term(reference_u, reference_s, reference_vh.mT, weights)
    )
    torch.testing.assert_close(u.mT @ u, torch.eye(6).expand_as(u), atol=1e-5, rtol=0)  # U orthonormal
    torch.testing.assert_close((u * s.unsqueeze(-2)) @ v.mT, c, atol=1e-5, rtol=1e-5)


@pytest.mark.parametrize("case", ["ill_conditioned", "rank_deficient", "zero", "lapack_asked_for"])
def test_an_ill_conditioned_batch_falls_back_to_lapack(case, monkeypatch):
    """... as every batch does with ``min_ratio=None`` (``SVDRNN(gram_min_ratio=None)``)."""
    torch.manual_seed(1)
    c = _well_conditioned()
    if case == "ill_conditioned":
        c[3] = c[3] @ torch.diag(torch.tensor([1.0, 1, 1, 1, 1, 1e-3]))  # one matrix with condition ~4,000
    elif case == "rank_deficient":
        c[5, :, 0] = c[5, :, 1]
    elif case == "zero":
        c[0] = 0
    calls = []
    real_svd = torch.linalg.svd
    monkeypatch.setattr(svdrnn.torch.linalg, "svd", lambda *a, **k: calls.append(1) or real_svd(*a, **k))
    u, s, v = square_svd(c, None if case == "lapack_asked_for" else svdrnn.GRAM_MIN_RATIO)
    assert calls == [1]
    reference_u, reference_s, reference_vh = real_svd(c)
    torch.testing.assert_close((u, s, v), (reference_u, reference_s, reference_vh.mT))
    assert torch.isfinite(u).all() and torch.isfinite(v).all()


def test_the_fast_path_has_the_svd_gradient():
    """gradcheck in float64 through the eigh path (the cell's gradcheck may take either path)."""
    torch.manual_seed(2)
    c = _well_conditioned(batch=3, m=4, dtype=torch.float64).requires_grad_()
    weights = torch.rand(3, 4, dtype=torch.float64)

    def fast(matrix):
        eigenvalues = torch.linalg.eigvalsh(matrix.mT @ matrix)
        assert (eigenvalues[..., 0] > svdrnn.GRAM_MIN_RATIO * eigenvalues[..., -1]).all()
        return _recurrent_term(*square_svd(matrix), weights)

    assert gradcheck(fast, (c,), eps=1e-6, atol=1e-5)
    # and the gradient equals the one through LAPACK's SVD
    loss = sum(t.square().sum() for t in fast(c))
    (fast_grad,) = torch.autograd.grad(loss, c)
    u, s, vh = torch.linalg.svd(c)
    loss = sum(t.square().sum() for t in _recurrent_term(u, s, vh.mT, weights))
    (lapack_grad,) = torch.autograd.grad(loss, c)
    torch.testing.assert_close(fast_grad, lapack_grad)
