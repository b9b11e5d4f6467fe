"""Broad critic network (BCN): a Broad Learning System whose output is Q(s, a).

``Q(s, a) = [1 | Z | H] W`` (Eq. (7), with an intercept) on standardised inputs ``x = (s, a)``:

* ``Z`` feature nodes (Eq. (3)-(4)): ``tanh([x, 0.1] W_f + beta_f)``, plain random windows
  (``W_f`` at unit pre-activation variance), fixed after initialisation so that the ridge fit
  and the actor's step see the same features; ``bcn.action_windows`` more windows read the
  action alone, and ``bcn.state_windows`` the state alone (with enhancement nodes of their
  own, ``bcn.state_enhancement_nodes``).
* ``H`` enhancement nodes (Eq. (5)-(6)): ``tanh(shrink * ([Z, 0.1] W_h - mu_h) / scale +
  beta_h)`` with orthogonalised random ``W_h``; ``scale`` is a per-node standard deviation
  (``enh_scale="std"``) or BLS's ``max |pre|``.
* ``beta`` ~ U(-sqrt 3, sqrt 3) and ``mu_h`` give the nodes real offsets, so Q can be a
  constant or even in the action (``features="v2"``). ``features="v1"``, the stored runs'
  construction, has neither and no intercept column: its Q is nearly odd in ``x``.
* ``bcn.action_terms`` adds a second-order block in the action ``a`` (standardised), with
  coefficients of ``K`` random state nodes ``z_s``: ``[z_s | a (x) [1, z_s] | a_i a_j]``.
  Under ``features="v4"`` the windows read the state alone, so this block is Q's only path
  from the action: ``Q = v(s) + g(s)^T a + a^T M a``, and dQ/da is fitted directly.
* ``W`` by ridge regression (Eq. (9), corrected), in float64, in the primal or the dual form
  (whichever is smaller) by Cholesky, with an SVD least-squares fallback.

The input statistics and enhancement scales are measured once (:meth:`BroadFeatures.calibrate`:
the warm-up buffer under v2, the first fit's data under v1) and shared by the online and the
target output weights (Eq. (14)); ``bcn.recalibrate_every`` measures them again during a run
(:meth:`BCN.recalibrate`). :meth:`BCN.grow` adds nodes and updates ``W`` exactly
(Eq. (10)-(13), corrected: a Cholesky extension by the Schur complement, or a Woodbury solve).
The forward pass is a differentiable graph, so ``dQ/da`` reaches the actor. The training
rules (``bcn.rule``) and the evidence behind them are on the book's method page.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor, nn

from .config import BCNConfig

DTYPE = torch.float64
BIAS = 0.1  # BLS appends a constant 0.1 column before each random layer.


# --------------------------------------------------------------------------- ridge
@dataclass
class RidgeState:
    """What an exact incremental update needs from the last fit."""

    x: Tensor  # raw inputs of the fit (N, d), to scale new enhancement blocks
    A: Tensor  # node outputs used in the fit (N, L)
    Y: Tensor  # targets (N, 1)
    lam: float
    form: str  # "primal" or "dual"
    chol: Tensor  # Cholesky factor of A^T A + lam I (primal) or A A^T + lam I (dual)


def ridge(A: Tensor, Y: Tensor, lam: float, form: str | None = None
          ) -> tuple[Tensor, RidgeState | None]:
    """``W = argmin ||A W - Y||^2 + lam ||W||^2`` in float64.

    Primal ``W = (A^T A + lam I_L)^{-1} A^T Y`` when ``L <= N``, else dual
    ``W = A^T (A A^T + lam I_N)^{-1} Y`` (Eq. (9) corrected). Returns the weights and the
    factorisation (``None`` when Cholesky failed and the SVD fallback was used).
    ``form`` forces "primal" or "dual" (for tests and benchmarks).
    """
    A = A.to(DTYPE)
    Y = Y.to(DTYPE).reshape(A.shape[0], -1)
    n, L = A.shape
    form = form or ("primal" if L <= n else "dual")
    gram = A.T @ A if form == "primal" else A @ A.T
    gram.diagonal().add_(lam)
    chol, info = torch.linalg.cholesky_ex(gram)
    if int(info) == 0:
        if form == "primal":
            W = torch.cholesky_solve(A.T @ Y, chol)
        else:
            W = A.T @ torch.cholesky_solve(Y, chol)
        if torch.isfinite(W).all():
            return W, RidgeState(torch.empty(0), A, Y, lam, form, chol)
    return ridge_lstsq(A, Y, lam), None


def ridge_lstsq(A: Tensor, Y: Tensor, lam: float) -> Tensor:
    """Reference solve: SVD least squares on ``[A; sqrt(lam) I] W = [Y; 0]``."""
    A = A.to(DTYPE)
    Y = Y.to(DTYPE).reshape(A.shape[0], -1)
    L = A.shape[1]
    aug = torch.cat([A, math.sqrt(lam) * torch.eye(L, dtype=DTYPE, device=A.device)])
    rhs = torch.cat([Y, torch.zeros(L, Y.shape[1], dtype=DTYPE, device=A.device)])
    return torch.linalg.lstsq(aug, rhs, driver="gelsd").solution


def gram_solve(M: Tensor, rhs: Tensor, lower_only: bool = False) -> tuple[Tensor, bool]:
    """``M^{-1} rhs`` for ``M = A^T A + lam I`` (Eq. (9)): by Cholesky, else, where M is
    singular to rounding (lam below float64's resolution of A^T A), by SVD least squares,
    whose minimum-norm solution then regularises in lam's place. Returns the solution and
    whether Cholesky succeeded; ``lower_only``: only M's lower triangle is filled."""
    chol, info = torch.linalg.cholesky_ex(M)  # reads the lower triangle only
    if int(info) == 0:
        return torch.cholesky_solve(rhs, chol), True
    if lower_only:  # the fallback reads all of M: mirror the lower triangle
        M = M.tril() + M.tril(-1).T
    return torch.linalg.lstsq(M, rhs, driver="gelsd").solution, False


def ridge_add_columns(state: RidgeState, H: Tensor) -> tuple[Tensor, RidgeState | None]:
    """Exact ridge weights for ``[A | H]`` from the factorisation of ``A`` (Eq. (11)-(13)).

    Primal: block Cholesky, ``chol' = [[L, 0], [F^T, chol(S)]]`` with ``F = L^{-1} A^T H``
    and the Schur complement ``S = H^T H + lam I - F^T F``. Dual: Woodbury on
    ``K' = K + H H^T``. Returns ``(W', state')``; ``state'`` is ``None`` on breakdown,
    in which case ``W'`` comes from a full solve.
    """
    A, Y, lam = state.A, state.Y, state.lam
    H = H.to(DTYPE)
    A_new = torch.cat([A, H], dim=1)
    p = H.shape[1]
    if state.form == "primal":
        F = torch.linalg.solve_triangular(state.chol, A.T @ H, upper=False)
        S = H.T @ H - F.T @ F
        S.diagonal().add_(lam)
        chol_s, info = torch.linalg.cholesky_ex(S)
        if int(info) != 0:
            W, st = ridge(A_new, Y, lam)
            return W, st
        L = state.chol.shape[0]
        chol = torch.zeros(L + p, L + p, dtype=DTYPE, device=A.device)
        chol[:L, :L] = state.chol
        chol[L:, :L] = F.T
        chol[L:, L:] = chol_s
        W = torch.cholesky_solve(A_new.T @ Y, chol)
    else:
        u = torch.cholesky_solve(Y, state.chol)  # K^{-1} Y
        V = torch.cholesky_solve(H, state.chol)  # K^{-1} H
        T = H.T @ V
        T.diagonal().add_(1.0)
        alpha = u - V @ torch.linalg.solve(T, H.T @ u)  # (K + H H^T)^{-1} Y
        W = A_new.T @ alpha
        K = state.chol @ state.chol.T + H @ H.T
        chol, info = torch.linalg.cholesky_ex(K)
        if int(info) != 0:
            return W, None
    return W, RidgeState(state.x, A_new, Y, lam, state.form, chol)


def lower_gram(A: Tensor, blocks: int = 4) -> Tensor:
    """``A^T A`` correct on and below the diagonal only (``bcn.fused``), in ``blocks`` block
    rows: (blocks + 1) / (2 blocks) of the full product's arithmetic. The blocks above the
    diagonal stay zero (within the diagonal blocks the upper part is filled too): read it
    with ``tril`` or a Cholesky factorisation of the lower triangle."""
    L = A.shape[1]
    G = torch.zeros(L, L, dtype=A.dtype, device=A.device)
    edges = [round(i * L / blocks) for i in range(blocks + 1)]
    for r0, r1 in zip(edges[:-1], edges[1:]):
        G[r0:r1, :r1] = A[:, r0:r1].T @ A[:, :r1]
    return G


# --------------------------------------------------------------------------- nodes
def _uniform(shape: tuple[int, ...], gen: torch.Generator) -> Tensor:
    return 2 * torch.rand(shape, generator=gen, dtype=DTYPE) - 1


def _orthogonal(rows: int, cols: int, gen: torch.Generator) -> Tensor:
    """Orthonormal columns (rows >= cols) or rows (rows < cols), as BLS's ``orth``."""
    if rows >= cols:
        return torch.linalg.qr(_uniform((rows, cols), gen)).Q
    return torch.linalg.qr(_uniform((cols, rows), gen)).Q.T.contiguous()


class _Fixed(nn.Module):
    """A random layer whose float64 buffers are cast once per dtype and cached."""

    def cast(self, name: str, dtype: torch.dtype) -> Tensor:
        cache = self.__dict__.setdefault("_cache", {})
        key = (name, dtype, self.weight.device)  # a module moved to another device recasts
        if key not in cache:
            cache[key] = getattr(self, name).to(dtype)
        return cache[key]

    def uncache(self) -> None:
        self.__dict__.pop("_cache", None)


def _tanh(x: Tensor) -> Tensor:
    """tanh as 2 sigmoid(2x) - 1: the same function, faster than torch.tanh on a CPU."""
    return 2 * torch.sigmoid(2 * x) - 1


def _aug(x: Tensor) -> Tensor:
    return torch.cat([x, torch.full((x.shape[0], 1), BIAS, dtype=x.dtype, device=x.device)], dim=1)


class _Window(_Fixed):
    """A window of feature-mapping nodes, Eq. (3): ``theta([x, 0.1] W_f + beta_f)``.

    ``inputs`` (an input slice) feeds the window from some inputs only (an action window
    reads the action alone); the other rows of ``W_f`` are zero. The weights give the
    pre-activation about unit variance on standardised inputs; ``biased`` draws each node's
    ``beta_f`` at that scale, ``U(-sqrt 3, sqrt 3)`` (``bcn.features="v2"``), else zero.
    """

    def __init__(self, in_dim: int, nodes: int, act: str, gen: torch.Generator,
                 inputs: slice | None = None, biased: bool = False):
        super().__init__()
        if inputs is None:
            weight = _uniform((in_dim + 1, nodes), gen) * math.sqrt(3 / (in_dim + 1))
        else:
            k = len(range(in_dim)[inputs])
            weight = torch.zeros(in_dim + 1, nodes, dtype=DTYPE)
            rows = torch.cat([torch.arange(in_dim)[inputs], torch.tensor([in_dim])])
            weight[rows] = _uniform((k + 1, nodes), gen) * math.sqrt(3 / (k + 1))
        self.register_buffer("weight", weight)
        self.register_buffer("bias", math.sqrt(3) * _uniform((nodes,), gen) if biased
                             else torch.zeros(nodes, dtype=DTYPE))
        self.biased = biased
        self.act = act

    def forward(self, x: Tensor) -> Tensor:
        z = _aug(x) @ self.cast("weight", x.dtype)
        if self.biased:
            z = z + self.cast("bias", x.dtype)
        return _tanh(z) if self.act == "tanh" else z


class _Enhancement(_Fixed):
    """A block of enhancement nodes fed by some feature windows, Eq. (5):
    ``tanh(shrink * (pre - shift) / scale + beta_h)`` with ``pre = [Z, 0.1] W_h``.

    ``biased`` (``bcn.features="v2"``) centres each node on its calibration mean
    (``shift``) and draws ``beta_h ~ U(-sqrt 3, sqrt 3)``, at the scale of the scaled
    pre-activation; otherwise both are zero (BLS as its authors wrote it).
    """

    def __init__(self, sources: tuple[int, ...], in_dim: int, nodes: int, shrink: float,
                 mode: str, gen: torch.Generator, biased: bool = False):
        super().__init__()
        self.sources = sources
        self.shrink = shrink
        self.mode = mode
        self.biased = biased
        self.register_buffer("weight", _orthogonal(in_dim + 1, nodes, gen))
        self.register_buffer("scale", torch.ones(nodes if mode == "std" else 1, dtype=DTYPE))
        self.register_buffer("shift", torch.zeros(nodes, dtype=DTYPE))
        self.register_buffer("bias", math.sqrt(3) * _uniform((nodes,), gen) if biased
                             else torch.zeros(nodes, dtype=DTYPE))
        self.calibrated = False

    def pre(self, zs: list[Tensor]) -> Tensor:
        z = torch.cat([zs[i] for i in self.sources], dim=1)
        return _aug(z) @ self.cast("weight", z.dtype)

    def calibrate(self, zs: list[Tensor]) -> None:
        pre = self.pre(zs)
        if self.biased:
            self.shift.copy_(pre.mean(dim=0))
            pre = pre - self.shift
        s = pre.abs().max() if self.mode == "max" else pre.std(dim=0)
        self.scale.copy_(torch.clamp(s, min=1e-8))
        self.calibrated = True
        self.uncache()

    def forward(self, zs: list[Tensor]) -> Tensor:
        # tanh(u) = 2 sigmoid(2u) - 1 with u = shrink (pre - shift) / scale + beta_h, folded
        # into one product: 2u = aug(z) @ (2 W shrink / scale) + 2 (beta_h - shrink shift / scale)
        z = torch.cat([zs[i] for i in self.sources], dim=1)
        u2 = _aug(z) @ self.cast("folded", z.dtype)
        if self.biased:
            u2 = u2 + self.cast("offset", z.dtype)
        return 2 * torch.sigmoid(u2) - 1

    @property
    def folded(self) -> Tensor:
        return self.weight * (2 * self.shrink / self.scale)

    @property
    def offset(self) -> Tensor:
        return 2 * (self.bias - self.shrink * self.shift / self.scale)


class BroadFeatures(nn.Module):
    """The random layers of a BCN, shared by its online and target output weights."""

    def __init__(self, in_dim: int, cfg: BCNConfig, gen: torch.Generator, act_dim: int = 0):
        super().__init__()
        self.in_dim = in_dim
        self.act_dim = act_dim  # the last act_dim inputs are the action (bcn.action_scale)
        self.cfg = cfg
        self.register_buffer("mean", torch.zeros(in_dim, dtype=DTYPE))
        self.register_buffer("std", torch.ones(in_dim, dtype=DTYPE))
        self.calibrated = False
        self.dtype = torch.float32 if cfg.precision == "float32" else DTYPE
        self.biased = cfg.features != "v1"
        self.windows = nn.ModuleList()
        self.enhancements = nn.ModuleList()
        # column blocks of A, in order of creation; "c" is the intercept column (v2)
        self.order: list[tuple[str, int]] = [("c", 0)] if self.biased else []
        # v4: the nodes read the state alone; the action enters through the action terms
        state = slice(0, in_dim - act_dim)
        self.node_inputs = state if cfg.features == "v4" and act_dim else None
        for _ in range(cfg.windows):
            self._add_window(cfg.feature_nodes, gen, self.node_inputs)
        actions = slice(in_dim - act_dim, in_dim) if act_dim else None
        for _ in range(cfg.action_windows if actions else 0):
            self._add_window(cfg.feature_nodes, gen, actions)
        self._add_enhancement(tuple(range(len(self.windows))), cfg.enhancement_nodes, gen)
        if cfg.state_windows and act_dim:  # a block of A that is a function of s alone
            first = len(self.windows)
            for _ in range(cfg.state_windows):
                self._add_window(cfg.feature_nodes, gen, state)
            self._add_enhancement(tuple(range(first, len(self.windows))),
                                  cfg.state_enhancement_nodes, gen)
        if cfg.action_terms and act_dim:  # Q to second order in a, with coefficients of s
            self.action_state = _Window(in_dim, cfg.action_terms, "tanh", gen, state,
                                        self.biased)
            self.order.append(("q", 0))

    # -- structure
    def _add_window(self, nodes: int, gen: torch.Generator, inputs: slice | None = None) -> None:
        self.windows.append(_Window(self.in_dim, nodes, self.cfg.feature_act, gen, inputs,
                                    self.biased))
        self.order.append(("z", len(self.windows) - 1))

    def _add_enhancement(self, sources: tuple[int, ...], nodes: int, gen: torch.Generator) -> None:
        if nodes == 0:
            return
        width = sum(self.windows[i].weight.shape[1] for i in sources)
        self.enhancements.append(_Enhancement(sources, width, nodes, self.cfg.shrink,
                                              self.cfg.enh_scale, gen, self.biased))
        self.order.append(("h", len(self.enhancements) - 1))

    def _block_width(self, kind: str, i: int) -> int:
        if kind == "c":
            return 1
        if kind == "q":
            k, m = self.cfg.action_terms, self.act_dim
            return k + m * (k + 1) + m * (m + 1) // 2
        mod = self.windows[i] if kind == "z" else self.enhancements[i]
        return mod.weight.shape[1]

    @property
    def width(self) -> int:
        """Number of nodes L, the columns of A."""
        return sum(self._block_width(k, i) for k, i in self.order)

    @property
    def enhancement_mask(self) -> Tensor:
        """Boolean mask of the enhancement columns of A (where dropout applies)."""
        return torch.cat([torch.full((self._block_width(k, i),), k == "h") for k, i in self.order]
                         ).to(self.mean.device)

    # -- computation
    def calibrate(self, x: Tensor) -> None:
        """Freeze the input standardisation and enhancement scales on the data ``x``."""
        x = x.to(DTYPE)
        self.mean.copy_(x.mean(0))
        std = x.std(0)
        if self.cfg.constant_inputs == "unit":  # a constant input keeps its raw scale
            std = torch.where(std < 1e-6, torch.ones_like(std), std)
        self.std.copy_(torch.clamp(std, min=1e-6))
        if self.act_dim:  # input scaling: the action varies action_scale times faster
            self.std[self.in_dim - self.act_dim:] /= self.cfg.action_scale
        self.calibrated = True
        self._calibrate_new_blocks(x)

    def recalibrate(self, x: Tensor) -> None:
        """Measure every scale again on ``x``: the same random weights, placed where x is."""
        for e in self.enhancements:
            e.calibrated = False
        self.calibrate(x)

    def _calibrate_new_blocks(self, x: Tensor) -> None:
        zs = self._windows(x.to(DTYPE))
        for e in self.enhancements:
            if not e.calibrated:
                e.calibrate(zs)

    def _standardise(self, x: Tensor) -> Tensor:
        return (x - self.mean.to(x.dtype)) / self.std.to(x.dtype)

    def _action_terms(self, x: Tensor, centre: Tensor | None = None) -> Tensor:
        """``[z_s | a (x) [1, z_s] | a_i a_j (i <= j)]`` on the standardised action ``a`` and
        ``bcn.action_terms`` random nodes ``z_s`` of the state: with the output weights, any
        ``Q = v(s) + g(s)^T a + a^T M a`` whose ``v, g`` the nodes span, so ``dQ/da = g(s) +
        2 M a`` is fitted directly (a second-order expansion of Q in the action). ``centre``
        (``bcn.action_centre``): ``a`` is measured from these actions instead."""
        xs = self._standardise(x)
        acts = slice(self.in_dim - self.act_dim, self.in_dim)
        a = xs[:, acts] if centre is None else (  # the standardised distance from the centre
            (x[:, acts] - centre.to(x.dtype)) / self.std[acts].to(x.dtype))
        z = self.action_state(xs)
        phi = torch.cat([torch.ones_like(z[:, :1]), z], dim=1)
        i, j = torch.triu_indices(self.act_dim, self.act_dim, device=x.device)
        return torch.cat([z, (a[:, :, None] * phi[:, None, :]).flatten(1), a[:, i] * a[:, j]], 1)

    def _windows(self, x: Tensor) -> list[Tensor]:
        xs = self._standardise(x)
        if not self.cfg.fused:
            return [w(xs) for w in self.windows]
        # bcn.fused: every window's Eq. (3) in one product, then split into the windows
        W, b, widths = self._fused_weight(x.dtype)
        z = _aug(xs) @ W
        if self.biased:
            z = z + b
        return list(torch.split(_tanh(z) if self.cfg.feature_act == "tanh" else z, widths, 1))

    def _fused_weight(self, dtype: torch.dtype) -> tuple[Tensor, Tensor, list[int]]:
        """The windows' weights and biases side by side, cast once per dtype and number of
        windows."""
        key = (dtype, len(self.windows), self.mean.device)
        cache = self.__dict__.setdefault("_fused", {})
        if key not in cache:
            cache.clear()
            cache[key] = (torch.cat([w.weight for w in self.windows], 1).to(dtype),
                          torch.cat([w.bias for w in self.windows]).to(dtype),
                          [w.weight.shape[1] for w in self.windows])
        return cache[key]

    def forward(self, x: Tensor, centre: Tensor | None = None) -> Tensor:
        """A = [1 | Z | H] (v2; [Z | H] for v1) for inputs x (N, d), in ``bcn.precision``,
        differentiable in x; ``centre``: the actions the action terms are measured from."""
        x = x.to(self.dtype)
        zs = self._windows(x)
        hs = [e(zs) for e in self.enhancements]
        ones = torch.ones(x.shape[0], 1, dtype=x.dtype, device=x.device) if self.biased else None
        quad = self._action_terms(x, centre) if hasattr(self, "action_state") else None
        return torch.cat([ones if k == "c" else quad if k == "q" else zs[i] if k == "z"
                          else hs[i] for k, i in self.order], dim=1)

    def grow(self, feature_nodes: int, enhancement_nodes: int, gen: torch.Generator,
             x: Tensor) -> list[tuple[str, int]]:
        """Add a window of ``feature_nodes`` with ``enhancement_nodes`` fed by it, or (with no
        new features) ``enhancement_nodes`` fed by all windows. New scales come from ``x``.
        Returns the new column blocks."""
        before = len(self.order)
        if feature_nodes > 0:
            self._add_window(feature_nodes, gen, self.node_inputs)
            sources: tuple[int, ...] = (len(self.windows) - 1,)
        else:
            sources = tuple(range(len(self.windows)))
        self._add_enhancement(sources, enhancement_nodes, gen)
        self._calibrate_new_blocks(x)
        return self.order[before:]

    def block_outputs(self, x: Tensor, blocks: list[tuple[str, int]]) -> Tensor:
        zs = self._windows(x.to(self.dtype))
        return torch.cat([zs[i] if k == "z" else self.enhancements[i](zs) for k, i in blocks], dim=1)


# --------------------------------------------------------------------------- BCN
class BCN(nn.Module):
    """One broad network: shared random features, online weights ``W`` and target ``W_t``."""

    def __init__(self, in_dim: int, cfg: BCNConfig, gen: torch.Generator, act_dim: int = 0):
        super().__init__()
        self.cfg = cfg
        self.gen = gen
        self.features = BroadFeatures(in_dim, cfg, gen, act_dim)
        L = self.features.width
        self.register_buffer("weight", torch.zeros(L, 1, dtype=DTYPE))
        self.register_buffer("target_weight", torch.zeros(L, 1, dtype=DTYPE))
        self.state: RidgeState | None = None
        self.gram: Tensor | None = None  # fit="accumulate": forgotten sums of A^T A, A^T y
        self.rhs: Tensor | None = None
        self.fits = 0

    def forward(self, x: Tensor, target: bool = False, centre: Tensor | None = None) -> Tensor:
        """Q for inputs ``x = [s, a]`` (N, d) as float32 (N,); Eq. (7)."""
        A = self.features(x, centre)
        W = self.target_weight if target else self.weight
        return (A @ W.to(A.dtype)).squeeze(-1).to(torch.float32)

    def fit(self, x: Tensor, y: Tensor, centre: Tensor | None = None) -> float:
        """Ridge-fit ``W`` to targets ``y`` on inputs ``x`` (Eq. (9)); return the normalised
        squared error of the *previous* W on this fresh batch (a held-out loss)."""
        x = x.detach().to(DTYPE)
        y = y.detach().to(DTYPE).reshape(-1, 1)
        if not self.features.calibrated:
            self.features.calibrate(x)
        with torch.no_grad():
            A = self.features(x, centre).to(DTYPE)  # nodes in bcn.precision, ridge in float64
            held_out = float(((A @ self.weight - y) ** 2).mean() / (y.var() + 1e-12))
            p = self.cfg.dropout
            if p > 0:  # inverted dropout on enhancement nodes, during the fit only
                enh = self.features.enhancement_mask
                drop = enh & (torch.rand(A.shape[1], generator=self.gen, dtype=DTYPE) < p
                              ).to(A.device)  # drawn on the CPU generator of the random layers
                A = A * torch.where(enh, (~drop).to(DTYPE) / (1 - p), 1.0)
            if self.cfg.fit == "accumulate":
                W = self._accumulate(A, y)
                self.state = RidgeState(x, A, y, self.cfg.lam, "stats", torch.empty(0))
            else:
                W, self.state = ridge(A, y, self.cfg.lam)
                if self.state is not None:
                    self.state.x = x
            self.weight.copy_(W)
        return held_out

    def _accumulate(self, A: Tensor, y: Tensor, reset: bool = False) -> Tensor:
        """Ridge on exponentially forgotten statistics of every batch seen:
        ``G <- f G + A^T A``, ``b <- f b + A^T y``, ``W = (G + lam I)^{-1} b``."""
        f = 0.0 if reset or self.gram is None else self.cfg.forget
        AtA = lower_gram(A) if self.cfg.fused else A.T @ A
        self.gram = AtA if f == 0 else self.gram.mul_(f).add_(AtA)
        self.rhs = A.T @ y if f == 0 else self.rhs.mul_(f).add_(A.T @ y)
        self.fits += 1
        if not reset and f != 0 and (self.fits - 1) % self.cfg.solve_every != 0:
            return self.weight  # bcn.solve_every: keep W until the next solve
        M = self.gram.clone()
        M.diagonal().add_(self.cfg.lam)
        return gram_solve(M, self.rhs, lower_only=self.cfg.fused)[0]

    def recalibrate(self, x: Tensor) -> None:
        """Re-place the nodes on ``x`` (``bcn.recalibrate_every``) and keep Q where it was:
        the online and target weights are ridge-refitted (Eq. (9)) to their old Q on x, and
        the accumulated statistics restart from the online refit, weighted as the
        ``batch / (1 - forget)`` samples they held."""
        x = x.detach().to(DTYPE)
        with torch.no_grad():
            A = self.features(x).to(DTYPE)
            q, q_t = A @ self.weight, A @ self.target_weight
            self.features.recalibrate(x)
            A = self.features(x).to(DTYPE)
            M = A.T @ A
            rhs = A.T @ torch.cat([q, q_t], dim=1)
            M.diagonal().add_(self.cfg.lam)
            W = gram_solve(M, rhs)[0]
            self.weight.copy_(W[:, :1])
            self.target_weight.copy_(W[:, 1:])
            if self.cfg.fit == "accumulate" and self.gram is not None:
                M.diagonal().sub_(self.cfg.lam)
                batch = self.state.A.shape[0] if self.state is not None else len(x)
                mass = batch / (1 - self.cfg.forget) / len(x)
                self.gram, self.rhs = M * mass, rhs[:, :1] * mass
            self.state = None  # the last fit's factorisation is of the old nodes

    def soft_update(self, tau: float) -> None:
        """Eq. (14): ``W_t <- (1 - tau) W_t + tau W``; the features are shared, not averaged."""
        self.target_weight.lerp_(self.weight, tau)

    def grow(self, feature_nodes: int, enhancement_nodes: int, x: Tensor | None = None,
             y: Tensor | None = None) -> None:
        """Incremental learning: add nodes and update ``W`` exactly for the last fit.

        New target weights start equal to the new online ones. Without a stored fit
        (none yet, or ``x, y`` given) the new weights come from a refit on ``x, y``.
        """
        if x is None:
            if self.state is None:
                raise RuntimeError("grow() needs a previous fit or data x, y")
            x = self.state.x
        blocks = self.features.grow(feature_nodes, enhancement_nodes, self.gen, x)
        with torch.no_grad():
            if self.cfg.fit == "accumulate":  # restart the statistics from the last batch
                st = self.state
                xs, ys = (st.x, st.Y) if y is None and st is not None else (x, y)
                W = self._accumulate(self.features(xs).to(DTYPE), ys.to(DTYPE).reshape(-1, 1),
                                     reset=True)
            elif self.state is not None and y is None:
                H = self.features.block_outputs(self.state.x, blocks)
                W, self.state = ridge_add_columns(self.state, H)
                if self.state is not None:
                    self.state.x = x
            else:
                W, self.state = ridge(self.features(x), y, self.cfg.lam)
        L_old = self.weight.shape[0]
        self.weight = W.clone()
        self.target_weight = torch.cat([self.target_weight, W[L_old:]])
