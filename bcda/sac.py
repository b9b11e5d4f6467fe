"""SAC with twin MLP critics or twin broad critics (BCDA-SAC, Eq. (17)-(18)).

Squashed-Gaussian actor, automatic entropy tuning toward ``-dim(A)``, one actor and one
target update per environment step. Deviation from the paper: Eq. (17) writes no
``(1 - d)`` and no ``r`` inside; we use ``y = r + gamma (1 - d) (min_i Q_t^i(s', a') -
alpha log pi(a'|s'))`` with ``a' ~ pi(s')``. SAC has no target actor, so Eq. (15) is unused
(as the paper says: "target networks are used only for the BCN critics").
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np
import torch
from torch import Tensor, nn

from .config import SACConfig
from .critics import Critic, adam, make_critic, network
from .utils import Batch, PhaseTimer, torch_device


class GaussianActor(nn.Module):
    """``a = tanh(mu + sigma * eps) * scale + bias`` with its log-density."""

    def __init__(self, obs_dim: int, act_dim: int, cfg: SACConfig, low: np.ndarray,
                 high: np.ndarray):
        super().__init__()
        self.net = network([obs_dim, *cfg.hidden, 2 * act_dim], cfg.precision)
        self.log_std_min, self.log_std_max = cfg.log_std_min, cfg.log_std_max
        self.register_buffer("scale", torch.as_tensor((high - low) / 2, dtype=torch.float32))
        self.register_buffer("bias", torch.as_tensor((high + low) / 2, dtype=torch.float32))

    def forward(self, obs: Tensor) -> tuple[Tensor, Tensor]:
        mean, log_std = self.net(obs).chunk(2, dim=-1)
        log_std = self.log_std_min + 0.5 * (self.log_std_max - self.log_std_min) * (
            torch.tanh(log_std) + 1)
        return mean, log_std

    def sample(self, obs: Tensor) -> tuple[Tensor, Tensor]:
        """A reparameterised action and its log-probability (tanh change of variables)."""
        mean, log_std = self(obs)
        eps = torch.randn_like(mean)
        u = mean + log_std.exp() * eps
        y = torch.tanh(u)
        log_prob = (-0.5 * eps.pow(2) - log_std - 0.5 * math.log(2 * math.pi)
                    - torch.log(self.scale * (1 - y.pow(2)) + 1e-6)).sum(-1)
        return y * self.scale + self.bias, log_prob

    def mode(self, obs: Tensor) -> Tensor:
        return torch.tanh(self(obs)[0]) * self.scale + self.bias


class SAC:
    """The SAC agent: Gaussian actor, entropy coefficient, twin critics (``critic_factory``'s,
    as in :class:`bcda.td3.TD3`)."""

    def __init__(self, cfg: SACConfig, obs_dim: int, act_dim: int, low: np.ndarray,
                 high: np.ndarray, critic_factory: Callable[..., Critic] = make_critic):
        self.cfg = cfg
        self.device = torch_device(cfg.device)
        self.actor = GaussianActor(obs_dim, act_dim, cfg, low, high).to(self.device)
        self.actor_optimizer = adam(self.actor.parameters(), cfg.policy_lr, cfg.fused_adam)
        self.critic = critic_factory(cfg, obs_dim, act_dim, cfg.n_critics, self.device)
        self.log_alpha = torch.tensor(math.log(cfg.alpha), requires_grad=cfg.autotune,
                                      device=self.device)
        self.alpha_optimizer = adam([self.log_alpha], cfg.alpha_lr, cfg.fused_adam)
        self.target_entropy = -cfg.target_entropy_scale * act_dim

    @torch.no_grad()
    def act(self, obs: np.ndarray, explore: bool) -> np.ndarray:
        o = torch.as_tensor(obs, dtype=torch.float32, device=self.device)
        return (self.actor.sample(o)[0] if explore else self.actor.mode(o)).cpu().numpy()

    def update(self, batch: Batch, step: int, timer: PhaseTimer) -> dict[str, float]:
        cfg = self.cfg
        alpha = self.log_alpha.detach().exp()
        with timer("critic"):
            with torch.no_grad():
                next_act, next_log_prob = self.actor.sample(batch.next_obs)
                # Eq. (18): min over the twin target critics; Eq. (17): entropy-augmented
                next_q = self.critic.q_target(batch.next_obs, next_act).min(dim=0).values
                next_q_value = batch.rew + cfg.gamma * (1 - batch.done) * (
                    next_q - alpha * next_log_prob)
            info = self.critic.fit(batch.obs, batch.act, next_q_value, step)
        info["next_q_value"] = float(next_q_value.mean())
        with timer("actor"):
            act, log_prob = self.actor.sample(batch.obs)
            q = self.critic.q(batch.obs, act).min(dim=0).values
            actor_loss = (alpha * log_prob - q).mean()
            self.actor_optimizer.zero_grad(set_to_none=True)
            actor_loss.backward(inputs=list(self.actor.parameters()))
            self.actor_optimizer.step()
            info["actor_loss"] = actor_loss.item()
            if cfg.autotune:
                alpha_loss = -(self.log_alpha * (log_prob.detach() + self.target_entropy)).mean()
                self.alpha_optimizer.zero_grad(set_to_none=True)
                alpha_loss.backward()
                self.alpha_optimizer.step()
            info["alpha"] = float(alpha)
        with timer("target"):  # Eq. (14)
            self.critic.soft_update(cfg.tau)
        return info
