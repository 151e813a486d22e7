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


def _with_an_ill_conditioned_matrix(case):
    """A well-conditioned batch but for one matrix (``case``); that matrix's index."""
    torch.manual_seed(1)
    c = _well_conditioned()
    if case == "ill_conditioned":
        c[3] = c[3] @ torch.diag(torch.tensor([1.0, 1, 1, 1, 1, 1e-3]))  # condition ~4,000
        return c, 3
    if case == "rank_deficient":
        c[5, :, 0] = c[5, :, 1]
        return c, 5
    c[0] = 0
    return c, 0


def _counting_lapack_svd(monkeypatch):
    """Patch ``torch.linalg.svd`` to record the batch size of each call; the list of sizes."""
    sizes, real_svd = [], torch.linalg.svd
    monkeypatch.setattr(svdrnn.torch.linalg, "svd", lambda c, *a, **k: sizes.append(c.shape[0]) or real_svd(c, *a, **k))
    return sizes


@pytest.mark.parametrize("case", ["ill_conditioned", "rank_deficient", "zero"])
def test_only_the_ill_conditioned_matrices_of_a_batch_go_to_lapack(case, monkeypatch):
    c, ill = _with_an_ill_conditioned_matrix(case)
    sizes = _counting_lapack_svd(monkeypatch)
    u, s, v = square_svd(c)
    assert sizes == [1]  # LAPACK saw that matrix alone
    monkeypatch.undo()
    reference_u, reference_s, reference_vh = torch.linalg.svd(c)
    torch.testing.assert_close((u[ill], s[ill], v[ill]), (reference_u[ill], reference_s[ill], reference_vh[ill].mT))
    weights = torch.rand(c.shape[:-1])
    torch.testing.assert_close(  # the others: the fast path's factors, as in the well-conditioned test
        _recurrent_term(u, s, v, weights), _recurrent_term(reference_u, reference_s, reference_vh.mT, weights)
    )
    assert torch.isfinite(u).all() and torch.isfinite(v).all()


@pytest.mark.parametrize("case", ["ill_conditioned", "rank_deficient", "zero", "lapack_asked_for"])
def test_the_whole_batch_goes_to_lapack_for_autograd_or_when_asked(case, monkeypatch):
    """Autograd through the factors (``tie_broadening=0``) sends a batch with an
    ill-conditioned matrix to LAPACK whole; ``min_ratio=None`` (``SVDRNN(gram_min_ratio=None)``)
    sends every batch, with either backward."""
    c = _well_conditioned() if case == "lapack_asked_for" else _with_an_ill_conditioned_matrix(case)[0]
    sizes = _counting_lapack_svd(monkeypatch)
    min_ratio = None if case == "lapack_asked_for" else svdrnn.GRAM_MIN_RATIO
    u, s, v = square_svd(c, min_ratio, tie_broadening=0)
    assert sizes == [len(c)]
    monkeypatch.undo()
    reference_u, reference_s, reference_vh = torch.linalg.svd(c)
    torch.testing.assert_close((u, s, v), (reference_u, reference_s, reference_vh.mT))
    if case == "lapack_asked_for":
        sizes = _counting_lapack_svd(monkeypatch)
        square_svd(c, None)
        assert sizes == [len(c)]


def test_the_fast_path_has_the_svd_gradient():
    """gradcheck in float64 through the eigh path (the cell's gradcheck may take either path)."""
    torch.manual_seed(2)
    c = _well_conditioned(batch=3, m=4, dtype=torch.float64).requires_grad_()
    weights = torch.rand(3, 4, dtype=torch.float64)

    def fast(matrix):
        eigenvalues = torch.linalg.eigvalsh(matrix.mT @ matrix)
        assert (eigenvalues[..., 0] > svdrnn.GRAM_MIN_RATIO * eigenvalues[..., -1]).all()
        return _recurrent_term(*square_svd(matrix, tie_broadening=0), weights)

    assert gradcheck(fast, (c,), eps=1e-6, atol=1e-5)
    # and the gradient equals the one through LAPACK's SVD
    loss = sum(t.square().sum() for t in fast(c))
    (fast_grad,) = torch.autograd.grad(loss, c)
    u, s, vh = torch.linalg.svd(c)
    loss = sum(t.square().sum() for t in _recurrent_term(u, s, vh.mT, weights))
    (lapack_grad,) = torch.autograd.grad(loss, c)
    torch.testing.assert_close(fast_grad, lapack_grad)


def _loss(u, s, v, weights):
    """A loss that reads the factors only through what they determine uniquely."""
    recurrent, singular = _recurrent_term(u, s, v, weights * torch.sigmoid(s))
    return recurrent.square().sum() + singular.sin().sum()


@pytest.mark.parametrize("min_ratio", [svdrnn.GRAM_MIN_RATIO, None], ids=["eigh", "lapack"])
def test_the_broadened_backward_is_the_exact_gradient_away_from_ties(min_ratio):
    torch.manual_seed(3)
    c = _well_conditioned(batch=3, m=5, dtype=torch.float64).requires_grad_()
    weights = torch.rand(3, 5, dtype=torch.float64)
    narrow = 1e-9  # the default's broadening moves well-separated pairs' terms by (broadening / gap)^2
    assert gradcheck(lambda m: _loss(*square_svd(m, min_ratio, narrow), weights), (c,), eps=1e-6, atol=1e-6)
    (broadened,) = torch.autograd.grad(_loss(*square_svd(c, min_ratio, narrow), weights), c)
    (through_autograd,) = torch.autograd.grad(_loss(*square_svd(c, min_ratio, tie_broadening=0), weights), c)
    torch.testing.assert_close(broadened, through_autograd, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("case", ["zero", "all_tied", "one_pair_tied"])
def test_the_gradient_is_finite_where_singular_values_tie(case):
    torch.manual_seed(4)
    q1, q2 = (torch.linalg.qr(torch.randn(2, 4, 4)).Q for _ in range(2))
    singular = {"zero": [0.0] * 4, "all_tied": [1.0] * 4, "one_pair_tied": [2.0, 1.0, 1.0, 0.5]}[case]
    c = ((q1 * torch.tensor(singular)) @ q2.mT).requires_grad_()
    weights = torch.rand(2, 4)
    (gradient,) = torch.autograd.grad(_loss(*square_svd(c), weights), c)
    assert torch.isfinite(gradient).all()
    if case == "zero":  # exactly tied (rounding parts the others a little): autograd divides by zero
        (through_autograd,) = torch.autograd.grad(_loss(*square_svd(c, tie_broadening=0), weights), c)
        assert not torch.isfinite(through_autograd).all()  # what the broadening mends


def test_an_svdrnn_gets_a_finite_gradient_from_a_zero_input_sequence():
    torch.manual_seed(5)
    cell = svdrnn.SVDRNN(2, 4)
    x = torch.zeros(6, 3, 2)  # (T, B, input): every cell state starts at zero, all singular values tied
    outputs, _ = cell.forward_sequence(x)
    outputs[-1].sum().backward()
    assert all(torch.isfinite(p.grad).all() for p in cell.parameters())


def test_a_bad_tie_broadening_is_refused():
    with pytest.raises(ValueError, match="tie_broadening must be >= 0"):
        square_svd(torch.eye(3)[None], tie_broadening=-1e-3)


def test_the_default_broadening_moves_a_well_separated_gradient_by_its_stated_bound():
    torch.manual_seed(6)
    c = _well_conditioned(batch=2, m=5, dtype=torch.float64).requires_grad_()
    weights = torch.rand(2, 5, dtype=torch.float64)
    (broadened,) = torch.autograd.grad(_loss(*square_svd(c), weights), c)
    (exact,) = torch.autograd.grad(_loss(*square_svd(c, tie_broadening=0), weights), c)
    singular = torch.linalg.svdvals(c.detach())
    gaps = (singular[:, :-1] ** 2 - singular[:, 1:] ** 2).min() / singular[:, 0].max() ** 2
    bound = (svdrnn.TIE_BROADENING / gaps) ** 2
    assert 0 < (broadened - exact).norm() / exact.norm() < bound
