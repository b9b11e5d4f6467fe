"""TD3 and DDPG, with an MLP critic or a broad critic (BCDA-TD3, BCDA-DDPG).

DDPG is TD3 with its tricks off (``DDPGConfig``: one critic, ``policy_delay=1``, no
target smoothing), as in Stable-Baselines3. With ``critic="bcn"`` this is Algorithm 1:
the critic is ridge-fitted to the targets of the corrected Eq. (2), and the actor ascends
``Q`` through the BCN's differentiable features.

Deviations from the paper: Eq. (2) drops ``r`` from the non-terminal target (we use
``y = r + gamma (1 - d) Q_t(s', pi_t(s'))``); the target network is updated on the actor's
schedule, as in TD3.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import torch
from torch import Tensor, nn

from .config import DDPGConfig
from .critics import Critic, adam, make_critic, network, polyak
from .utils import Batch, PhaseTimer, torch_device


class Actor(nn.Module):
    """Deterministic policy ``pi(s) = tanh(net(s)) * scale + bias`` within the action box."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...], low: np.ndarray,
                 high: np.ndarray, precision: str = "float32"):
        super().__init__()
        self.net = network([obs_dim, *hidden, act_dim], precision)
        self.register_buffer("scale", torch.as_tensor((high - low) / 2, dtype=torch.float32))
        self.register_buffer("bias", torch.as_tensor((high + low) / 2, dtype=torch.float32))

    def forward(self, obs: Tensor) -> Tensor:
        return torch.tanh(self.net(obs)) * self.scale + self.bias


class TD3:
    """The TD3 / DDPG agent: actor, target actor, and a critic behind the Critic protocol
    (``critic_factory``'s, :func:`bcda.critics.make_critic` unless a probe swaps in its own)."""

    def __init__(self, cfg: DDPGConfig, obs_dim: int, act_dim: int, low: np.ndarray,
                 high: np.ndarray, critic_factory: Callable[..., Critic] = make_critic):
        self.cfg = cfg
        self.device = torch_device(cfg.device)
        self.actor = Actor(obs_dim, act_dim, cfg.hidden, low, high, cfg.precision).to(self.device)
        self.actor_target = Actor(obs_dim, act_dim, cfg.hidden, low, high, cfg.precision
                                  ).to(self.device)
        self.actor_target.load_state_dict(self.actor.state_dict())
        self.actor_target.requires_grad_(False)
        self.actor_optimizer = adam(self.actor.parameters(), cfg.policy_lr, cfg.fused_adam)
        self.critic = critic_factory(cfg, obs_dim, act_dim, cfg.n_critics, self.device)
        if cfg.critic == "bcn":  # bcn.action_centre: the action terms' origin
            self.critic.centre = self.actor_target
        self.low = torch.as_tensor(low, dtype=torch.float32, device=self.device)
        self.high = torch.as_tensor(high, dtype=torch.float32, device=self.device)
        self.rng = np.random.default_rng(cfg.seed + 2)

    @torch.no_grad()
    def act(self, obs: np.ndarray, explore: bool) -> np.ndarray:
        """Actions for a batch of observations; Gaussian exploration noise when exploring."""
        o = torch.as_tensor(obs, dtype=torch.float32, device=self.device)
        a = self.actor(o).cpu().numpy()
        if explore:
            scale = self.actor.scale.cpu().numpy()
            a = a + self.rng.normal(0.0, self.cfg.exploration_noise, a.shape) * scale
        return np.clip(a, self.low.cpu().numpy(), self.high.cpu().numpy())

    def update(self, batch: Batch, step: int, timer: PhaseTimer) -> dict[str, float]:
        cfg = self.cfg
        with timer("critic"):
            with torch.no_grad():
                next_act = self.actor_target(batch.next_obs)
                if cfg.target_policy_noise > 0:  # TD3 target policy smoothing
                    noise = (torch.randn_like(next_act) * cfg.target_policy_noise).clamp(
                        -cfg.target_noise_clip, cfg.target_noise_clip) * self.actor.scale
                    next_act = torch.maximum(torch.minimum(next_act + noise, self.high), self.low)
                # Eq. (2) corrected (DDPG, one critic) and Eq. (16) (TD3, min of twins)
                next_q = self.critic.q_target(batch.next_obs, next_act).min(dim=0).values
                next_q_value = batch.rew + cfg.gamma * (1 - batch.done) * next_q
            info = self.critic.fit(batch.obs, batch.act, next_q_value, step)
        info["next_q_value"] = float(next_q_value.mean())
        if step % cfg.policy_delay == 0:
            with timer("actor"):  # ascend the first critic, as in DDPG and TD3
                actor_loss = -self.critic.q(batch.obs, self.actor(batch.obs), heads=1)[0].mean()
                self.actor_optimizer.zero_grad(set_to_none=True)
                actor_loss.backward(inputs=list(self.actor.parameters()))
                self.actor_optimizer.step()
                info["actor_loss"] = actor_loss.item()
            with timer("target"):  # Eq. (14) and (15)
                self.critic.soft_update(cfg.tau)
                polyak(self.actor_target, self.actor, cfg.tau)
        return info
