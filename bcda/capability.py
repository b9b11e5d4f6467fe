"""Capability tests of a critic: can it represent the functions a Q-function must be?

On real (s, a) samples of a task under the random policy, a regressor is fitted to four
targets and scored on held-out samples:

* ``constant``: Q = 100 everywhere (a value that sits at its bound, as on InvertedPendulum);
* ``action_cost``: -|a|^2 (Reacher's control cost: even in the action);
* ``reward``: the task's one-step reward r(s, a);
* ``bowl``: -|(a - c(s)) / scale|^2, a concave bowl around a state-dependent best action
  c(s) inside the action box (what Q looks like near a good policy).

Scores: the held-out normalised squared error (NMSE, error over the target's variance; for
a target constant on the sample, the RMSE over its mean magnitude) and, where the target
has an action gradient, the mean cosine of dQ/da with it: the direction the actor climbs.
The bounds (:func:`bounds`) come from an MLP regressor's scores on the same data
(:func:`mlp_regressor`, stored in ``data/diagnostics/capability_mlp.json``).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import torch
from torch import Tensor

from .bcn import BCN, gram_solve
from .config import BCNConfig
from .critics import mlp
from .envs import make_env

TARGETS = ("constant", "action_cost", "reward", "bowl")
CONSTANT = 100.0
DTYPE = torch.float64

Regressor = Callable[["Sample", Tensor], Callable[[Tensor], Tensor]]
"""``fit(train, y)`` returns ``predict(x)``, differentiable in ``x = [s, a]``."""


@dataclass
class Sample:
    """Transitions of the random policy: observations, actions, rewards, the action box."""

    obs: Tensor
    act: Tensor
    rew: Tensor
    low: Tensor
    high: Tensor

    @property
    def x(self) -> Tensor:
        return torch.cat([self.obs, self.act], dim=1)

    def split(self, n: int) -> tuple["Sample", "Sample"]:
        """The first ``n`` samples and the rest (later episodes: held out)."""
        def part(s: slice) -> Sample:
            return Sample(self.obs[s], self.act[s], self.rew[s], self.low, self.high)
        return part(slice(0, n)), part(slice(n, None))


def random_policy_sample(task: str, steps: int, seed: int = 0) -> Sample:
    """``steps`` transitions of uniform random actions on ``task`` (episodes reset as they end)."""
    env = make_env(task)
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    S, A, R = [], [], []
    for _ in range(steps):
        a = env.action_space.sample()
        nxt, r, term, trunc, _ = env.step(a)
        S.append(obs)
        A.append(a)
        R.append(r)
        obs = env.reset()[0] if term or trunc else nxt
    low, high = env.action_space.low, env.action_space.high
    env.close()
    t = lambda v: torch.as_tensor(np.asarray(v), dtype=DTYPE)  # noqa: E731
    return Sample(t(S), t(A), t(R), t(low), t(high))


def target(sample: Sample, name: str, reference: Sample) -> tuple[Tensor, Tensor | None]:
    """Target values on ``sample`` and their action gradient (None for the reward: unknown).
    The bowl's centre is a fixed random smooth map of the state, standardised on
    ``reference`` (the training part), half-way to the box's edges at most."""
    S, A = sample.obs, sample.act
    if name == "constant":
        return torch.full((len(S),), CONSTANT, dtype=DTYPE), torch.zeros_like(A)
    if name == "action_cost":
        return -(A ** 2).sum(1), -2 * A
    if name == "reward":
        return sample.rew, None
    if name == "bowl":
        gen = torch.Generator().manual_seed(123)
        V = torch.randn(S.shape[1], A.shape[1], generator=gen, dtype=DTYPE) / math.sqrt(S.shape[1])
        mean, std = reference.obs.mean(0), reference.obs.std(0).clamp(min=1e-6)
        half = (sample.high - sample.low) / 2
        centre = (sample.high + sample.low) / 2 + 0.5 * half * torch.tanh(((S - mean) / std) @ V)
        u = (A - centre) / half
        return -(u ** 2).sum(1), -2 * u / half
    raise ValueError(f"target: expected one of {', '.join(TARGETS)}, got {name!r}")


def state_value(sample: Sample, reference: Sample, hidden: int = 32, seed: int = 7) -> Tensor:
    """A fixed random smooth function of the state (a 32-unit tanh map of the state
    standardised on ``reference``): the part of Q that a learning policy makes dominant,
    added under the bowl by ``scripts/value_fit_probe.py`` and its capability test."""
    g = torch.Generator().manual_seed(seed)
    S = sample.obs
    U = torch.randn(S.shape[1], hidden, generator=g, dtype=DTYPE) * 2 / math.sqrt(S.shape[1])
    b, v = (torch.randn(hidden, generator=g, dtype=DTYPE) for _ in range(2))
    mean, std = reference.obs.mean(0), reference.obs.std(0).clamp(min=1e-6)
    return torch.tanh(((S - mean) / std) @ U + b) @ v


def value_bowl_score(fit: Regressor, train: Sample, test: Sample, ratio: float
                     ) -> dict[str, float]:
    """:func:`score` of the bowl under :func:`state_value`, scaled to ``ratio`` times the
    bowl's standard deviation: held-out ``nmse`` of the sum and the ``cosine`` of dQ/da with
    the bowl's gradient (the value has none)."""
    bowl, _ = target(train, "bowl", train)
    bowl_test, grad = target(test, "bowl", train)
    v = state_value(train, train)
    k = ratio * bowl.std() / v.std()
    y, y_test = bowl + k * v, bowl_test + k * state_value(test, train)
    x = test.x.clone().requires_grad_(True)
    q = fit(train, y)(x)
    dq = torch.autograd.grad(q.sum(), x)[0][:, -test.act.shape[1]:]
    return {"nmse": float(((q.detach() - y_test) ** 2).mean() / y_test.var()),
            "cosine": float(torch.nn.functional.cosine_similarity(dq, grad, dim=1).mean())}


def near_policy(sample: Sample, ref: Sample, sigma: float = 0.1, seed: int = 0,
                policy: int = 5) -> Sample:
    """``sample``'s states with the actions a learning actor takes: a random smooth policy
    (drawn from ``policy``; within 80 % of the box's half-width of its centre) plus Gaussian
    exploration noise of ``sigma`` half-widths (DDPG's 0.1; drawn from ``seed``), clipped to
    the box. The policy reads the state standardised on ``ref``'s, so that it is one function
    of the state on every sample. A critic's replay holds such actions once the actor has
    moved off the uniform warm-up; another ``policy`` gives the actions an actor's step
    moves to."""
    S, R = sample.obs, ref.obs
    V = torch.randn(S.shape[1], sample.act.shape[1], dtype=DTYPE,
                    generator=torch.Generator().manual_seed(policy)) / math.sqrt(S.shape[1])
    half, mid = (sample.high - sample.low) / 2, (sample.high + sample.low) / 2
    pi = mid + 0.8 * half * torch.tanh(((S - R.mean(0)) / R.std(0).clamp(min=1e-6)) @ V)
    noise = sigma * half * torch.randn(sample.act.shape, generator=torch.Generator().manual_seed(
        seed), dtype=DTYPE)
    act = torch.minimum(torch.maximum(pi + noise, sample.low), sample.high)
    return Sample(S, act, sample.rew, sample.low, sample.high)


def calibrated_bcn(cfg: BCNConfig, train: Sample, seed: int = 0) -> BCN:
    """One BCN of ``cfg`` for ``train``'s inputs, its scales calibrated as in a run (v2: on
    the whole warm-up buffer, here the training sample; v1: by its first fit)."""
    net = BCN(train.x.shape[1], cfg, torch.Generator().manual_seed(seed),
              act_dim=train.act.shape[1])
    if cfg.features != "v1":
        net.features.calibrate(train.x)
    return net


def policy_action(ref: Sample) -> Callable[[Tensor], Tensor]:
    """The noise-free action of :func:`near_policy`'s policy for states (what a run's target
    actor gives), as a map of states to actions."""
    def pi(obs: Tensor) -> Tensor:
        blank = Sample(obs, torch.zeros(len(obs), ref.act.shape[1], dtype=DTYPE), ref.rew,
                       ref.low, ref.high)
        return near_policy(blank, ref, sigma=0.0).act
    return pi


def bcn_regressor(cfg: BCNConfig, seed: int = 0, warm: Sample | None = None,
                  centre: Callable[[Tensor], Tensor] | None = None) -> Regressor:
    """:func:`calibrated_bcn`, then one ridge fit of Eq. (9). ``warm``: calibrate on these
    samples instead (a run's uniform warm-up, when the fit is to later, near-policy data).
    ``centre`` (with ``bcn.action_centre``): a map of states to the actions the action terms
    are measured from, such as :func:`policy_action`."""
    def fit(train: Sample, y: Tensor) -> Callable[[Tensor], Tensor]:
        net = calibrated_bcn(cfg, warm or train, seed)
        s_dim = train.obs.shape[1]

        def at(x: Tensor) -> Tensor | None:
            return centre(x[:, :s_dim].detach()) if centre else None
        net.fit(train.x, y, centre=at(train.x))
        return lambda x: net(x, centre=at(x)).to(DTYPE)
    return fit


def mlp_regressor(steps: int = 3_000, lr: float = 3e-4, seed: int = 0) -> Regressor:
    """A 256-256 ReLU MLP on standardised inputs, Adam on minibatches of 256: the reference
    for the bounds (the critic of MLP-DDPG, trained as a plain regressor)."""

    def fit(train: Sample, y: Tensor) -> Callable[[Tensor], Tensor]:
        torch.manual_seed(seed)
        x = train.x.float()
        mean, std = x.mean(0), x.std(0).clamp(min=1e-6)
        net = mlp([x.shape[1], 256, 256, 1])
        opt = torch.optim.Adam(net.parameters(), lr=lr)
        yf = y.float()
        for _ in range(steps):
            i = torch.randint(0, len(x), (256,))
            loss = ((net((x[i] - mean) / std).squeeze(1) - yf[i]) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
        return lambda q: net((q.float() - mean) / std).squeeze(1).to(DTYPE)
    return fit


def score(fit: Regressor, train: Sample, test: Sample, name: str,
          noise: float = 0.0) -> dict[str, float]:
    """Held-out ``nmse`` and, where the target has an action gradient, ``cosine``, against
    the clean target. ``noise``: Gaussian noise of that many standard deviations of the
    target is added to the training targets, as TD targets carry noise."""
    y_train, _ = target(train, name, train)
    if noise:
        gen = torch.Generator().manual_seed(1)
        y_train = y_train + noise * y_train.std() * torch.randn(
            len(y_train), generator=gen, dtype=y_train.dtype)
    y, dy = target(test, name, train)
    predict = fit(train, y_train)
    x = test.x.clone().requires_grad_(True)
    q = predict(x)
    err = ((q.detach() - y) ** 2).mean()
    flat = bool(y.std() <= 1e-9 * max(1.0, float(y.abs().mean())))
    out = {"nmse": float(err.sqrt() / y.abs().mean() if flat else err / y.var())}
    if dy is not None and name != "constant":
        dq = torch.autograd.grad(q.sum(), x)[0][:, -test.act.shape[1]:]
        out["cosine"] = float(torch.nn.functional.cosine_similarity(dq, dy, dim=1).mean())
    return out



def lambda_strength(sample: Sample, cfg: BCNConfig, lams: tuple[float, ...],
                    seed: int = 0) -> list[dict[str, float]]:
    """How strongly each ridge parameter acts on one BCN's fit of the one-step reward:
    the Gram matrix A^T A's conditioning (0: singular), lambda over its smallest and its
    largest eigenvalue, for ``sample``'s node outputs A; whether A^T A + lambda I factorises
    (else a run's solve falls back to SVD, :func:`bcda.bcn.gram_solve`); and how far the
    output weights W (Eq. (9)), solved as a run solves them, move from those of the first
    lambda, relative to their norm. A lambda far below the smallest eigenvalue
    leaves W as it is: a comparison of such lambdas compares one algorithm with itself."""
    net = BCN(sample.x.shape[1], cfg, torch.Generator().manual_seed(seed),
              act_dim=sample.act.shape[1])
    net.features.calibrate(sample.x)
    with torch.no_grad():
        A = net.features(sample.x).to(DTYPE)
    gram = A.T @ A
    eig = torch.linalg.eigvalsh(gram)
    rhs = A.T @ sample.rew.reshape(-1, 1)
    eye = torch.eye(gram.shape[0], dtype=DTYPE)
    solves = [gram_solve(gram + lam * eye, rhs) for lam in lams]  # as a run solves
    smallest = max(float(eig[0]), 0.0)  # a singular Gram's is 0 up to rounding
    w0 = solves[0][0]
    return [{"lam": lam, "smallest / largest eigenvalue": smallest / float(eig[-1]),
             "lam / smallest eigenvalue": lam / smallest if smallest > 0 else float("inf"),
             "lam / largest eigenvalue": lam / float(eig[-1]),
             "Cholesky factorises": cholesky,
             "relative change of W": float((w - w0).norm() / w0.norm())}
            for lam, (w, cholesky) in zip(lams, solves)]


TRAIN, HELD_OUT = 10_000, 2_000
"""Random-policy steps the tests fit on, and the later steps they score on."""
V2 = BCNConfig(ensemble=1)
"""The default broad critic (one BCN of the default rule, v2 construction)."""
V3 = BCNConfig(ensemble=1, features="v3", feature_act="linear", enh_scale="max")
"""v2 on BLS's linear feature nodes and max-scaled enhancement nodes."""
V1 = BCNConfig(ensemble=1, features="v1", action_windows=0)
"""The first stored construction: no node biases, no intercept."""
V4 = BCNConfig(ensemble=1, features="v4", action_windows=0, action_terms=50)
"""v2's nodes on the state alone, the action to second order (``bcn.features="v4"``)."""
V4_CENTRED = BCNConfig(ensemble=1, features="v4", action_windows=0, action_terms=50,
                       action_centre="target_policy")
"""v4 with the action terms' action measured from the policy's (``bcn.action_centre``)."""
STATE_BLOCK = BCNConfig(ensemble=1, state_windows=5, state_enhancement_nodes=250,
                        enhancement_nodes=250)
"""v2 with a block fed by the state alone, about as many nodes as v2 (751 against 701)."""


def reference_rows(path=None) -> list[dict]:
    """The stored scores (``scripts/capability_scores.py``): v1, v2 and the MLP reference."""

    path = Path(path or Path(__file__).resolve().parent.parent / "data" / "diagnostics"
                / "capability.json")
    return json.loads(path.read_text())["rows"]


def bounds(task: str, name: str, rows: list[dict] | None = None) -> dict[str, float]:
    """The bounds of one test, from the MLP reference on the same data: NMSE at most three
    times the MLP's and at least 0.05 (a constant: the MLP's relative RMSE, at least 1 %),
    cosine at least the MLP's less 0.1 and at most 0.9. The MLP meets every bound."""
    mlp = next(r for r in rows or reference_rows()
               if (r["task"], r["regressor"], r["target"]) == (task, "mlp", name))
    if name == "constant":
        return {"nmse": max(0.01, mlp["nmse"])}
    out = {"nmse": max(0.05, 3 * mlp["nmse"])}
    if "cosine" in mlp:
        out["cosine"] = min(0.9, mlp["cosine"] - 0.1)
    return out


def passes(scores: dict[str, float], limit: dict[str, float]) -> bool:
    """Whether ``scores`` meet ``limit``: NMSE at or under, cosine at or above."""
    return scores["nmse"] <= limit["nmse"] and scores.get("cosine", 1.0) >= limit.get("cosine", -1.0)


def even_fraction(net: BCN, x: Tensor) -> float:
    """The share of the node energy (intercept left out) in the part of A that is even in the
    standardised input: reflect x about the calibration mean, A_even = (A(x) + A(x')) / 2."""
    f = net.features
    mirror = 2 * f.mean - x.to(DTYPE)
    with torch.no_grad():
        a, b = f(x).to(DTYPE), f(mirror).to(DTYPE)
    keep = torch.cat([torch.full((f._block_width(k, i),), k != "c") for k, i in f.order])
    even, odd = (a + b)[:, keep] / 2, (a - b)[:, keep] / 2
    return float((even ** 2).sum() / ((even ** 2).sum() + (odd ** 2).sum()))


def replay(path: Path | str) -> dict[str, np.ndarray]:
    """A stored replay (``scripts/policy_replay_probe.py``): states, actions, observed
    return-to-go, episode ids, and masks of the warm-up steps and of the kept steps (not the
    last 300 steps of a truncated trajectory, whose return depends on the time left)."""
    with np.load(path) as d:
        return dict(d)


def episode_split(d: dict[str, np.ndarray], seed: int = 0) -> tuple[Sample, Sample, Sample]:
    """The warm-up, and the learned phase's kept steps split by whole episodes: 80 % fitted,
    20 % scored, so that no neighbour of a scored step is fitted (return-to-go as ``rew``)."""
    def part(rows: np.ndarray) -> Sample:
        t = lambda v: torch.as_tensor(v, dtype=DTYPE)  # noqa: E731
        return Sample(t(d["obs"][rows]), t(d["act"][rows]), t(d["ret"][rows]), t(d["low"]),
                      t(d["high"]))
    learned = ~d["warm"] & d["kept"]
    ids = np.unique(d["episode"][learned])
    scored = np.random.default_rng(seed).permutation(ids)[: max(1, len(ids) // 5)]
    test = learned & np.isin(d["episode"], scored)
    return (part(np.flatnonzero(d["warm"])), part(np.flatnonzero(learned & ~test)),
            part(np.flatnonzero(test)))


def joined(a: Sample, b: Sample) -> Sample:
    """``a``'s samples then ``b``'s (the warm-up and the fitted episodes: a run's buffer)."""
    return Sample(torch.cat([a.obs, b.obs]), torch.cat([a.act, b.act]),
                  torch.cat([a.rew, b.rew]), a.low, a.high)
