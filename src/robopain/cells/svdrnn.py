"""SVDRNN (thesis section 2.4, eq. 2.12): an LSTM whose cell state is an m x m matrix.

The cell state ``C_t`` is a matrix; the output is read from its singular values:

    R_{t-1} = U_{t-1} diag(h_{t-1}) V_{t-1}^T              (recurrent term, m x m)
    I = sigma(P_i(x_t) + R_{t-1} + b_i),  F = sigma(P_f(x_t) + R_{t-1} + b_f)
    o = sigma(W_o x_t + V_o h_{t-1} + b_o)                  (vector, m)
    C_t = F * C_{t-1} + I * tanh(P_c(x_t) + R_{t-1} + b_c)
    U_t, S_t, V_t^T = SVD(C_t)
    h_t = o * sigma(S_t)

``P_*(x)`` is a learned linear map of the input to an m x m matrix: the thesis'
``W diag(h^{l-1})`` for an input of size m, generalised to any input size. Because
``U`` and ``V`` come from an SVD, ``U diag(h) V^T`` is the SVD of a unique matrix
(sign flips of paired singular vectors cancel). State ``(h, C, U, V)``; ``U`` and
``V`` start as identities. Autograd through an SVD needs distinct singular values,
which random cell states have almost surely; a zero input at the first step is not
random: it gives a zero cell state, whose singular values are all tied, and a
non-finite gradient (about half of the xor sequences start so, and every sequential
MNIST image starts with a zero pixel). The cell therefore differentiates its SVD with
a broadened backward pass (:class:`_BroadenedSVD`), finite at ties.

The SVD of the whole batch of cell states is the cell's cost (see
:func:`square_svd`): it is taken from the symmetric eigendecomposition of ``C^T C``,
about twice as fast as LAPACK's SVD on the CPU for 50 x 50 matrices (a whole training
batch of the paper add task 1.38x, ``benchmarks/svdrnn_speed.py``), and falls back
to ``torch.linalg.svd`` for the ill-conditioned matrices of a batch, where squaring
``C`` would cost accuracy.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from robopain.cells.base import RecurrentCell, State, orthogonal_blocks, xavier_normal_blocks

#: ``square_svd`` uses the eigendecomposition of ``C^T C`` only when every matrix has
#: ``s_min^2 > GRAM_MIN_RATIO * s_max^2`` (condition number below about 32): float32
#: eigenvalues carry an absolute error of roughly ``m * eps * s_max^2``, so this keeps
#: the smallest one's relative error below about 0.3 %.
GRAM_MIN_RATIO = 1e-3


#: :func:`square_svd`'s default ``tie_broadening``: near-tied pairs of singular values
#: (``|s_i^2 - s_j^2|`` within about this fraction of ``s_max^2``) no longer blow up the
#: gradient; farther apart pairs keep their exact term to a relative ``(broadening / gap)^2``.
#: Chosen on the smoke profile's validation losses against 0 (exact), 1e-6, 1e-4 and 0.1
#: (``benchmarks/results/svdrnn_broadening/``, docs/cells.md).
TIE_BROADENING = 1e-2


def square_svd(
    c: Tensor, min_ratio: float | None = GRAM_MIN_RATIO, tie_broadening: float = TIE_BROADENING
) -> tuple[Tensor, Tensor, Tensor]:
    """SVD ``c = U diag(S) V^T`` of a batch of square matrices ``(..., m, m)``.

    Returns ``(U, S, V)`` (``V``, not ``V^T``) with ``S`` descending, like
    ``torch.linalg.svd`` up to the signs of paired singular vectors. The singular values
    come from ``eigh(c^T c)`` (``S^2`` and ``V``) and ``U = c V diag(S)^-1``; a matrix
    with ``S_min^2 <= min_ratio * S_max^2`` (or not finite) goes to ``torch.linalg.svd``
    instead, as every matrix does with ``min_ratio=None``. With ``tie_broadening=0`` the
    whole batch goes there when one matrix must (autograd's gradient of the eigh path is
    non-finite for such a matrix even where it is not used).

    The gradient is :class:`_BroadenedSVD`'s, defined where singular values tie (a zero
    matrix, whose are all tied, included), with ``tie_broadening`` the width of its
    broadening relative to ``S_max^2``; ``tie_broadening=0`` differentiates through the
    decomposition itself, as autograd does (the exact gradient, non-finite at ties).
    """
    if not tie_broadening >= 0:
        raise ValueError(f"tie_broadening must be >= 0 (0: autograd through the SVD), got {tie_broadening}")
    if tie_broadening == 0:
        return _decompose(c, min_ratio)
    return _BroadenedSVD.apply(c, min_ratio, tie_broadening)


def _decompose(c: Tensor, min_ratio: float | None, per_matrix: bool = False) -> tuple[Tensor, Tensor, Tensor]:
    """The factors of :func:`square_svd`. ``per_matrix``: only the ill-conditioned matrices
    of the batch go to LAPACK (else the whole batch does, as autograd through the factors
    needs: a matrix's gradient must not pass through the eigendecomposition it did not use,
    which is non-finite where its eigenvalues tie or vanish)."""
    if min_ratio is None:
        return _lapack_svd(c)
    eigenvalues, v = torch.linalg.eigh(c.mT @ c)  # ascending
    well_conditioned = eigenvalues[..., 0] > min_ratio * eigenvalues[..., -1]  # False where not finite
    if not bool(well_conditioned.all()):
        if not per_matrix or not bool(well_conditioned.any()):
            return _lapack_svd(c)
        ill = ~well_conditioned
        u_ill, singular_ill, v_ill = _lapack_svd(c[ill])
        eigenvalues = eigenvalues.clone()
        eigenvalues[ill] = 1.0  # placeholders, replaced below: keep the fast path's division finite
        u, singular, v = _from_gram(c, eigenvalues, v)
        u[ill], singular[ill], v[ill] = u_ill, singular_ill, v_ill
        return u, singular, v
    return _from_gram(c, eigenvalues, v)


def _from_gram(c: Tensor, eigenvalues: Tensor, v: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """``(U, S, V)`` of ``c`` from the ascending eigenpairs of ``c^T c``."""
    singular = eigenvalues.flip(-1).sqrt()
    v = v.flip(-1)
    return (c @ v) / singular.unsqueeze(-2), singular, v


def _lapack_svd(c: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    u, singular, vh = torch.linalg.svd(c)
    return u, singular, vh.mT


class _BroadenedSVD(torch.autograd.Function):
    """The SVD of square matrices with a backward pass that is finite where singular values tie.

    For a square ``C = U S V^T`` (all ``m x m``, ``S`` diagonal) and the gradients
    ``gU, gs, gV`` of a loss with respect to the factors, the gradient with
    respect to ``C`` is (Townsend 2016, "Differentiating the singular value decomposition";
    the terms in ``(I - U U^T)`` and ``(I - V V^T)`` vanish for square full factors)

        gC = U [ (F o (U^T gU - gU^T U)) S + diag(gs) + S (F o (V^T gV - gV^T V)) ] V^T,
        F_ij = 1 / (s_j^2 - s_i^2)  (i != j),   F_ii = 0,

    with ``o`` the elementwise product. Only ``F`` is singular, where two singular values
    tie: there the singular vectors of the pair are not unique (any rotation within their
    plane is as good), and a loss that reads them separately has no derivative. This
    backward replaces ``F`` by its Lorentzian broadening

        F_ij = d_ij / (d_ij^2 + e^2),   d_ij = s_j^2 - s_i^2,   e = broadening * max(s_max^2, tiny),

    which equals ``1 / d_ij`` to a relative ``(e / d_ij)^2`` for pairs well apart, stays
    below ``1 / (2 e)`` in size for close ones, and is 0 for an exact tie: the gradient then
    leaves the pair's singular vectors where they are. ``tiny`` (the dtype's smallest normal
    number) keeps ``e > 0`` for a zero matrix. The forward pass is :func:`_decompose`'s.
    A loss that reads the factors only through quantities they determine uniquely (``S``,
    ``U diag(w) V^T`` with ``w`` a function of ``S``) gets its exact gradient away from ties
    (``gradcheck`` in the tests).
    """

    @staticmethod
    def forward(ctx, c: Tensor, min_ratio: float | None, broadening: float):
        u, singular, v = _decompose(c, min_ratio, per_matrix=True)
        ctx.save_for_backward(u, singular, v)
        ctx.broadening = broadening
        return u, singular, v

    @staticmethod
    def backward(ctx, grad_u: Tensor | None, grad_s: Tensor | None, grad_v: Tensor | None):
        u, singular, v = ctx.saved_tensors
        squares = singular * singular
        difference = squares.unsqueeze(-2) - squares.unsqueeze(-1)  # [i, j] = s_j^2 - s_i^2
        scale = squares[..., :1].unsqueeze(-1).clamp(min=torch.finfo(singular.dtype).tiny)
        width = ctx.broadening * scale
        denominator = difference * difference + width * width  # 0 only where difference is (width^2 may underflow)
        f = torch.where(denominator > 0, difference / denominator.clamp(min=torch.finfo(singular.dtype).tiny), 0.0)
        inner = torch.diag_embed(grad_s) if grad_s is not None else torch.zeros_like(u)
        if grad_u is not None:
            projected = u.mT @ grad_u
            inner = inner + (f * (projected - projected.mT)) * singular.unsqueeze(-2)
        if grad_v is not None:
            projected = v.mT @ grad_v
            inner = inner + singular.unsqueeze(-1) * (f * (projected - projected.mT))
        return u @ inner @ v.mT, None, None


class SVDRNN(RecurrentCell):
    def __init__(
        self,
        input_size: int,
        hidden_size: int,
        gram_min_ratio: float | None = GRAM_MIN_RATIO,
        tie_broadening: float = TIE_BROADENING,
    ) -> None:
        """``gram_min_ratio``: :func:`square_svd`'s ``min_ratio`` (None: LAPACK's SVD at every
        step); ``tie_broadening``: its ``tie_broadening`` (0: autograd through the
        decomposition, non-finite where singular values tie)."""
        super().__init__(input_size, hidden_size)
        self.gram_min_ratio = gram_min_ratio
        self.tie_broadening = tie_broadening
        m = hidden_size
        self.matrix_inputs = nn.Linear(input_size, 3 * m * m)  # P_i, P_f, P_c and their biases
        self.output_inputs = nn.Linear(input_size, m)  # W_o, b_o
        self.output_recurrent = nn.Parameter(torch.empty(m, m))  # V_o
        self.reset_parameters()

    def reset_parameters(self) -> None:
        xavier_normal_blocks(self.matrix_inputs.weight, 3)
        nn.init.zeros_(self.matrix_inputs.bias)
        xavier_normal_blocks(self.output_inputs.weight, 1)
        nn.init.zeros_(self.output_inputs.bias)
        orthogonal_blocks(self.output_recurrent, 1)

    def initial_state(self, batch_size: int, like: Tensor) -> State:
        m = self.hidden_size
        eye = torch.eye(m, dtype=like.dtype, device=like.device).expand(batch_size, m, m).clone()
        return like.new_zeros(batch_size, m), like.new_zeros(batch_size, m, m), eye, eye.clone()

    def project_input(self, x: Tensor) -> Tensor:
        # One matmul with the two maps' weights stacked: concatenating the small weights
        # costs less than concatenating the (T, B, 3 m^2 + m) outputs.
        weight = torch.cat([self.matrix_inputs.weight, self.output_inputs.weight])
        bias = torch.cat([self.matrix_inputs.bias, self.output_inputs.bias])
        return nn.functional.linear(x, weight, bias)

    def step(self, projected: Tensor, state: State) -> tuple[Tensor, State]:
        h, c, u, v = state
        m = self.hidden_size
        batch = projected.shape[0]
        # split, not two slices: a slice's backward writes a zero tensor of all the gates
        matrix_part, output_part = projected.split([3 * m * m, m], dim=-1)
        # unbind, not matrices[:, k]: each select's backward would fill a zero tensor of all three
        input_part, forget_part, candidate_part = matrix_part.reshape(batch, 3, m, m).unbind(1)
        recurrent = (u * h.unsqueeze(-2)) @ v.mT  # U diag(h) V^T
        input_gate = torch.sigmoid(input_part + recurrent)
        forget_gate = torch.sigmoid(forget_part + recurrent)
        c = forget_gate * c + input_gate * torch.tanh(candidate_part + recurrent)
        output_gate = torch.sigmoid(output_part + h @ self.output_recurrent.T)
        u, singular, v = square_svd(c, self.gram_min_ratio, self.tie_broadening)
        h = output_gate * torch.sigmoid(singular)
        return h, (h, c, u, v)
