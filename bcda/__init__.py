"""bcda: DDPG, TD3 and SAC with an MLP or a broad (BLS) critic, for checking the BCDA paper.

>>> import bcda
>>> result = bcda.train(bcda.DDPGConfig(env_id="InvertedPendulum-v5", critic="bcn", steps=20_000))
"""

from .bcn import BCN, BroadFeatures, ridge
from .config import BCNConfig, Config, ConfigError, DDPGConfig, SACConfig, TD3Config, parse_lam
from .critics import BCNCritic, Critic, MLPCritic, make_critic
from .train import RunResult, train

__all__ = [
    "BCN", "BCNConfig", "BCNCritic", "BroadFeatures", "Config", "ConfigError", "Critic",
    "DDPGConfig", "MLPCritic", "RunResult", "SACConfig", "TD3Config", "make_critic",
    "parse_lam", "ridge", "train",
]
