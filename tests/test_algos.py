"""Every algorithm x critic pair runs, is deterministic for a seed, and writes its result."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import bcda
from bcda.config import CONFIGS

PAIRS = [(a, c) for a in CONFIGS for c in ("mlp", "bcn")]
SMOKE = dict(env_id="InvertedPendulum-v5", steps=300, learning_starts=100, batch_size=64,
             eval_every=100, eval_episodes=2, hidden=(64, 64), progress=False)


@pytest.mark.parametrize("algo,critic", PAIRS)
def test_smoke_run_is_deterministic_for_a_seed(algo, critic):
    cfg = CONFIGS[algo](critic=critic, **SMOKE)
    a, b = bcda.train(cfg), bcda.train(cfg)
    assert a.status == "ok" and a.steps == [100, 200, 300]
    assert all(np.isfinite(a.returns))
    assert a.returns == b.returns and a.returns_std == b.returns_std  # bitwise
    phases = a.timing["phases"]
    assert {"env", "critic", "actor", "target", "eval"} <= set(phases)
    assert phases["critic"]["calls"] == 200


@pytest.mark.parametrize("algo", ["ddpg", "sac"])
def test_a_critic_factory_builds_the_agents_critic_and_the_default_is_make_critic(algo):
    from bcda.critics import make_critic
    built = []

    def factory(config, obs_dim, act_dim, n, device=None):
        built.append((obs_dim, act_dim, n))
        return make_critic(config, obs_dim, act_dim, n, device)
    cfg = CONFIGS[algo](critic="bcn", **SMOKE)
    swapped, default = bcda.train(cfg, critic_factory=factory), bcda.train(cfg)
    assert built == [(4, 1, cfg.n_critics)]  # InvertedPendulum: 4 observations, 1 action
    assert swapped.returns == default.returns  # bitwise: the factory is the only change


def test_different_seeds_give_different_curves():
    cfg = CONFIGS["ddpg"](critic="bcn", **SMOKE)
    a = bcda.train(cfg)
    b = bcda.train(CONFIGS["ddpg"](critic="bcn", seed=1, **SMOKE))
    assert a.returns != b.returns


def test_cli_writes_curve_and_run_json(tmp_path):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "bcda", "train", "--env", "INP", "--algo", "td3", "--critic",
           "bcn", "--steps", "300", "--seed", "3", "--out", str(out), "--no-progress",
           "--set", "learning_starts=100", "--set", "batch_size=64", "--set", "eval_every=100",
           "--set", "eval_episodes=2", "--set", "bcn.lam=2**-20"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    run = json.loads((out / "run.json").read_text())
    assert run["config"]["algo"] == "td3" and run["config"]["seed"] == 3
    assert run["config"]["bcn"]["lam"] == 2**-20
    assert run["status"] == "ok"
    assert {"critic", "actor", "env", "eval", "target"} <= set(run["timing"]["phases"])
    assert run["provenance"]["versions"]["torch"].startswith("2.13.0")
    machine = run["provenance"]["machine"]
    assert machine["cpu"] and machine["cores"] >= 1
    if "cpu family" in Path("/proc/cpuinfo").read_text():  # x86 Linux lists them
        assert re.fullmatch(r"family \d+ model \d+ stepping \d+", machine["cpu_id"])
    lines = (out / "curve.csv").read_text().splitlines()
    assert lines[0] == "step,return,return_std" and len(lines) == 4
    assert bcda.RunResult.load(out).returns == run["returns"]


def test_keeping_freed_memory_changes_no_number(tmp_path):
    """utils.keep_freed_memory only changes where malloc gets memory: a BCDA-DDPG run is
    bit-identical with it and without it (BCDA_KEEP_FREED_MEMORY=0), and each run records
    which allocator setting timed it."""
    runs = {}
    for flag in ("1", "0"):
        out = tmp_path / flag
        cmd = [sys.executable, "-m", "bcda", "train", "--env", "INP", "--algo", "ddpg",
               "--critic", "bcn", "--steps", "300", "--out", str(out), "--no-progress",
               "--set", "learning_starts=100", "--set", "batch_size=64",
               "--set", "eval_every=100", "--set", "eval_episodes=2"]
        env = {**os.environ, "BCDA_KEEP_FREED_MEMORY": flag}
        subprocess.run(cmd, check=True, capture_output=True, text=True, env=env)
        runs[flag] = json.loads((out / "run.json").read_text())
    assert runs["1"]["timing"]["allocator"] == "keep freed"
    assert runs["0"]["timing"]["allocator"] == "default"
    assert runs["1"]["returns"] == runs["0"]["returns"]
    assert runs["1"]["returns_std"] == runs["0"]["returns_std"]


@pytest.mark.parametrize("args,msg", [
    (["--env", "NoSuchEnv-v0"], "env_id: unknown Gymnasium id"),
    (["--env", "CartPole-v1"], "Discrete action space"),
    (["--algo", "ppo"], "algo: expected one of ddpg, td3, sac"),
    (["--critic", "gp"], "critic: expected 'mlp' or 'bcn'"),
    (["--steps", "0"], "steps: expected an integer > 0"),
    (["--steps", "1000"], "steps: expected more than learning_starts=5000"),
    (["--seed", "1.5"], "seed: expected an integer"),
    (["--set", "bcn.lam=__import__('os').system('id')"], "lam: expected a number or '2**-N'"),
    (["--set", "bcn.lam=-1"], "lam: expected a finite number > 0"),
    (["--set", "bcn.dropout=1"], "bcn.dropout: expected a rate in [0, 1)"),
    (["--set", "bcn.ensemble=0"], "bcn.ensemble: expected an integer >= 1"),
    (["--set", "bcn.enhancement_nodes=-5"], "bcn.enhancement_nodes: expected an integer >= 0"),
    (["--set", "warp=9"], "--set warp: unknown key"),
])
def test_cli_bad_input_is_one_line_with_exit_code_2(tmp_path, args, msg):
    cmd = [sys.executable, "-m", "bcda", "train", "--out", str(tmp_path / "x"), *args]
    p = subprocess.run(cmd, capture_output=True, text=True)
    assert p.returncode == 2
    err = p.stderr.strip()
    assert msg in err and len(err.splitlines()) == 1 and "Traceback" not in err


@pytest.mark.parametrize("algo", ["ddpg", "sac"])
def test_bfloat16_path_matches_the_float32_reference(algo):
    """precision=bfloat16 runs the same maths: same initial weights, Q-values and actor
    gradients within bfloat16's ~3 significant digits of the float32 path."""
    import torch

    from bcda.train import make_agent

    def agent(precision):
        torch.manual_seed(0)
        cfg = CONFIGS[algo](critic="mlp", precision=precision)
        return make_agent(cfg, 17, 6, -np.ones(6), np.ones(6))

    ref, fast = agent("float32"), agent("bfloat16")
    for p, q in zip(ref.actor.parameters(), fast.actor.parameters()):
        assert torch.equal(p, q)
    g = torch.Generator().manual_seed(1)
    obs, act = torch.randn(256, 17, generator=g), torch.rand(256, 6, generator=g) * 2 - 1
    with torch.no_grad():
        q32, q16 = ref.critic.q(obs, act), fast.critic.q(obs, act)
    assert q16.dtype == torch.float32
    assert float((q16 - q32).norm() / q32.norm()) < 0.02

    def actor_grad(a):
        a.actor.zero_grad()
        pi = a.actor(obs) if algo == "ddpg" else a.actor.sample(obs)[0]
        a.critic.q(obs, pi, heads=1)[0].mean().backward(inputs=list(a.actor.parameters()))
        return torch.cat([p.grad.flatten() for p in a.actor.parameters()])

    torch.manual_seed(2)
    g32 = actor_grad(ref)
    torch.manual_seed(2)
    g16 = actor_grad(fast)
    assert float(torch.nn.functional.cosine_similarity(g32, g16, dim=0)) > 0.99
    assert float((g16 - g32).norm() / g32.norm()) < 0.1


def test_fused_adam_is_the_same_update_rounded_differently():
    import torch

    from bcda.bench import _buffer
    from bcda.train import make_agent
    from bcda.utils import PhaseTimer

    def trained(fused):
        torch.manual_seed(0)
        a = make_agent(CONFIGS["ddpg"](critic="mlp", fused_adam=fused), 4, 1, -np.ones(1),
                       np.ones(1))
        buf = _buffer(4, 1, 500)
        for i in range(20):
            a.update(buf.sample(64), 2 * i + 2, PhaseTimer())
        return torch.cat([p.detach().flatten() for p in a.actor.parameters()])

    plain, fused = trained(False), trained(True)
    diff = float((plain - fused).abs().max())
    assert 0 < diff < 1e-5  # the fused kernel is in use, and it computes the same update
