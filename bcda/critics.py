"""One critic protocol, two critics: an MLP trained by Adam and a BCN solved by ridge regression.

The algorithms only call :class:`Critic` methods; neither ever touches an optimizer or
an output weight directly, so ``critic="mlp"`` and ``critic="bcn"`` are interchangeable.
"""

from __future__ import annotations

import copy
from typing import Protocol

import torch
from torch import Tensor, nn

from .bcn import BCN
from .config import BCNConfig, Config


class Critic(Protocol):
    """``n`` Q-functions with targets: what DDPG (n=1), TD3 and SAC (n=2) need of a critic."""

    n: int

    def q(self, obs: Tensor, act: Tensor, heads: int | None = None) -> Tensor:
        """Q-values (heads, B) of the first ``heads`` critics, differentiable in ``act``."""
        ...

    def q_target(self, obs: Tensor, act: Tensor) -> Tensor:
        """Target-network Q-values (n, B), without gradient."""
        ...

    def fit(self, obs: Tensor, act: Tensor, target: Tensor, step: int) -> dict[str, float]:
        """Move every critic toward ``target`` (B,) on this batch; ``step`` is the env step."""
        ...

    def soft_update(self, tau: float) -> None:
        """Polyak-average the targets toward the online critics, Eq. (14)."""
        ...

    def calibrate(self, obs: Tensor, act: Tensor) -> None:
        """Measure input statistics on the warm-up data before the first fit (or nothing)."""
        ...

    def recalibrate(self, obs: Tensor, act: Tensor) -> None:
        """Measure them again on recent data, keeping each Q (or nothing)."""
        ...


def mlp(sizes: list[int]) -> nn.Sequential:
    """Linear layers with ReLU between them (none after the last)."""
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
        layers.append(nn.Linear(a, b))
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class BF16(nn.Module):
    """``net`` under CPU bfloat16 autocast, returning float32 (``precision="bfloat16"``):
    the matrix products run in bfloat16, the weights, gradients and Adam state stay float32."""

    def __init__(self, net: nn.Module):
        super().__init__()
        self.net = net

    def forward(self, x: Tensor) -> Tensor:
        with torch.autocast(x.device.type, dtype=torch.bfloat16):
            return self.net(x).float()


def network(sizes: list[int], precision: str = "float32") -> nn.Module:
    """An :func:`mlp` in the configured precision."""
    net = mlp(sizes)
    return BF16(net) if precision == "bfloat16" else net


def adam(params, lr: float, fused: bool = False) -> torch.optim.Adam:
    """Adam, with its fused kernel when ``fused`` (``Config.fused_adam``)."""
    return torch.optim.Adam(params, lr=lr, fused=True if fused else None)


def polyak(target: nn.Module, online: nn.Module, tau: float) -> None:
    """Eq. (15): ``theta_t <- (1 - tau) theta_t + tau theta`` for parameters and buffers."""
    with torch.no_grad():
        pairs = zip(list(target.parameters()) + list(target.buffers()),
                    list(online.parameters()) + list(online.buffers()), strict=True)
        for t, p in pairs:
            t.lerp_(p, tau)


class MLPCritic:
    """``n`` MLP Q-networks ``Q(s, a)`` with target copies and one Adam optimizer."""

    def __init__(self, obs_dim: int, act_dim: int, n: int, hidden: tuple[int, ...], lr: float,
                 precision: str = "float32", fused_adam: bool = False,
                 device: torch.device | None = None):
        self.n = n
        self.qf = nn.ModuleList(network([obs_dim + act_dim, *hidden, 1], precision)
                                for _ in range(n)).to(device)
        self.qf_target = copy.deepcopy(self.qf).requires_grad_(False)
        self.optimizer = adam(self.qf.parameters(), lr, fused_adam)

    def q(self, obs: Tensor, act: Tensor, heads: int | None = None) -> Tensor:
        x = torch.cat([obs, act], dim=1)
        return torch.stack([f(x).squeeze(-1) for f in self.qf[: heads or self.n]])

    def q_target(self, obs: Tensor, act: Tensor) -> Tensor:
        x = torch.cat([obs, act], dim=1)
        with torch.no_grad():
            return torch.stack([f(x).squeeze(-1) for f in self.qf_target])

    def fit(self, obs: Tensor, act: Tensor, target: Tensor, step: int) -> dict[str, float]:
        q = self.q(obs, act)
        loss = ((q - target) ** 2).mean(dim=1).sum()  # one MSBE per critic, summed
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()
        return {"critic_loss": loss.item() / self.n}

    def soft_update(self, tau: float) -> None:
        polyak(self.qf_target, self.qf, tau)

    def calibrate(self, obs: Tensor, act: Tensor) -> None:
        pass  # an MLP standardises nothing

    def recalibrate(self, obs: Tensor, act: Tensor) -> None:
        pass


def combine(qs: Tensor, how: str) -> Tensor:
    """Q of an ensemble from its members' Q-values (K, B): their minimum, or their median
    (Section III-C; for even K the mean of the middle two)."""
    if len(qs) == 1:
        return qs[0]
    return qs.min(dim=0).values if how == "min" else qs.quantile(0.5, dim=0)


class BCNCritic:
    """``n`` broad critics, each an ensemble of ``K`` BCNs combined by ``bcn.ensemble_q``
    (Section III-C: the median; BCDA-DDPG's default: the minimum of two).

    Every BCN has independent random features and is ridge-fitted to the same targets.
    Incremental learning is triggered here: ``il="fixed"`` grows every BCN once, at the
    first fit at or after ``il_step``; ``il="validation"`` tracks the held-out loss (each
    fit's batch scored by the previous weights, normalised by the target variance) and,
    every ``il_every`` fits, grows when its mean has not improved on the best so far, at
    most ``il_max_events`` times.
    """

    def __init__(self, obs_dim: int, act_dim: int, n: int, cfg: BCNConfig,
                 device: torch.device | None = None):
        self.n = n
        self.cfg = cfg
        gen = torch.Generator().manual_seed(int(torch.randint(0, 2**62, (1,))))
        self.qf = nn.ModuleList(  # drawn on the CPU, then moved: the same layers on any device
            nn.ModuleList(BCN(obs_dim + act_dim, cfg, gen, act_dim) for _ in range(cfg.ensemble))
            for _ in range(n)).to(device)
        self.centre: nn.Module | None = None  # bcn.action_centre: the policy, set by TD3
        self.il_events = 0
        self._fits = 0
        self._held_out: list[float] = []
        self._best = float("inf")

    def _centre(self, obs: Tensor) -> Tensor | None:
        """The actions the action terms are measured from (``bcn.action_centre``), or None."""
        if self.cfg.action_centre == "none":
            return None
        if self.centre is None:
            raise RuntimeError("bcn.action_centre: the agent has not set the critic's centre")
        with torch.no_grad():
            return self.centre(obs)

    def _q(self, obs: Tensor, act: Tensor, heads: int, target: bool) -> Tensor:
        x = torch.cat([obs, act], dim=1)
        c = self._centre(obs)
        out = []
        for members in self.qf[:heads]:
            out.append(combine(torch.stack([m(x, target, c) for m in members]),
                               self.cfg.ensemble_q))
        return torch.stack(out)

    def q(self, obs: Tensor, act: Tensor, heads: int | None = None) -> Tensor:
        # the actor may ascend the Polyak-averaged weights (bcn.policy_weights="target")
        return self._q(obs, act, heads or self.n, target=self.cfg.policy_weights == "target")

    def q_target(self, obs: Tensor, act: Tensor) -> Tensor:
        with torch.no_grad():
            return self._q(obs, act, self.n, target=True)

    def q_online(self, obs: Tensor, act: Tensor, heads: int | None = None) -> Tensor:
        """Q on the online output weights, whichever ``bcn.policy_weights`` the actor reads
        (the diagnostics compare what the fit holds with what the actor ascends)."""
        return self._q(obs, act, heads or self.n, target=False)

    def fit(self, obs: Tensor, act: Tensor, target: Tensor, step: int) -> dict[str, float]:
        x = torch.cat([obs, act], dim=1)
        c = self._centre(obs)
        held_out = [m.fit(x, target, c) for members in self.qf for m in members]
        self._fits += 1
        self._maybe_grow(step, sum(held_out) / len(held_out))
        return {"critic_loss": held_out[0]}

    def _maybe_grow(self, step: int, held_out: float) -> None:
        cfg = self.cfg
        if cfg.il == "fixed" and self.il_events == 0 and step >= cfg.il_step:
            self.grow(cfg.il_feature_nodes, cfg.il_enhancement_nodes)
        elif cfg.il == "validation":
            self._held_out.append(held_out)
            if self._fits % cfg.il_every == 0:
                mean = sum(self._held_out) / len(self._held_out)
                self._held_out.clear()
                if mean >= self._best and self.il_events < cfg.il_max_events:
                    self.grow(cfg.il_feature_nodes, cfg.il_enhancement_nodes)
                self._best = min(self._best, mean)

    def grow(self, feature_nodes: int, enhancement_nodes: int) -> None:
        """Add nodes to every BCN with the exact block update of its last fit."""
        for members in self.qf:
            for m in members:
                m.grow(feature_nodes, enhancement_nodes)
        self.il_events += 1

    def soft_update(self, tau: float) -> None:
        for members in self.qf:
            for m in members:
                m.soft_update(tau)

    def calibrate(self, obs: Tensor, act: Tensor) -> None:
        """v2: freeze each BCN's input and enhancement scales on the whole warm-up buffer
        (v1 measured them on its first minibatch, inside the first fit). A BCN already
        calibrated, as after a resumed checkpoint, is left as it is."""
        if self.cfg.features == "v1":
            return
        x = torch.cat([obs, act], dim=1)
        for members in self.qf:
            for m in members:
                if not m.features.calibrated:
                    m.features.calibrate(x)

    def recalibrate(self, obs: Tensor, act: Tensor) -> None:
        """``bcn.recalibrate_every``: every BCN's scales measured again on recent data."""
        x = torch.cat([obs, act], dim=1)
        for members in self.qf:
            for m in members:
                m.recalibrate(x)

    @property
    def nodes(self) -> int:
        """Nodes L of each BCN."""
        return self.qf[0][0].features.width


def make_critic(config: Config, obs_dim: int, act_dim: int, n: int,
                device: torch.device | None = None) -> Critic:
    """The one factory of critics: an MLP or a BCN critic with ``n`` heads, on ``device``."""
    if config.critic == "mlp":
        return MLPCritic(obs_dim, act_dim, n, config.hidden, config.critic_lr, config.precision,
                         config.fused_adam, device)
    return BCNCritic(obs_dim, act_dim, n, config.bcn, device)
