"""verify --replay: a stored run trained again equals its stored evaluations, bit for bit."""

import json

import pytest

from bcda import runs
from bcda.config import DDPGConfig, with_overrides
from bcda.replay import replay
from bcda.results import DATA
from bcda.train import train

QUICK = {"env_id": "InvertedPendulum-v5", "steps": 600, "learning_starts": 100,
         "eval_every": 100, "eval_episodes": 2, "batch_size": 64, "hidden": "32,32"}


def _store(config, tmp_path):
    path = tmp_path / "runs" / "run.json"
    runs.write_result(path, train(config), runs.config_key(config))
    return path


def test_a_stored_run_replays_bit_for_bit_and_a_changed_return_is_found(tmp_path):
    path = _store(with_overrides(DDPGConfig(), QUICK), tmp_path)
    r = replay(path, 400)
    assert r.identical and r.compared == 4 and r.same_machine and r.max_abs_difference == 0
    d = json.loads(path.read_text())
    d["returns"][2] += 1e-6  # the evaluation at step 300
    d["sha256"] = runs.checksum(d)
    path.write_text(json.dumps(d))
    r = replay(path, 400)
    assert not r.identical and r.first_difference == 300
    assert r.max_abs_difference == pytest.approx(1e-6, rel=1e-3)
    with pytest.raises(ValueError, match="before the first evaluation"):
        replay(path, 50)


def test_verify_replay_reports_each_run_and_fails_on_a_difference(tmp_path):
    import subprocess
    import sys

    path = _store(with_overrides(DDPGConfig(), QUICK), tmp_path)
    name = path.rename(path.with_name(f"INP-ddpg-mlp-s0-{json.loads(path.read_text())['key']}.json"))
    cmd = [sys.executable, "-m", "bcda", "verify", "--data", str(tmp_path), "--replay", "200",
           "--runs", "INP-*"]
    p = subprocess.run(cmd, capture_output=True, text=True)
    assert p.returncode == 0 and f"identical  {name.name}: 2 evaluations" in p.stdout + p.stderr
    p = subprocess.run(cmd + ["--set", "hidden=16,16"], capture_output=True, text=True)
    assert p.returncode == 1 and "DIFFERENT" in p.stdout + p.stderr


@pytest.mark.slow
def test_committed_protocol_runs_replay_bit_for_bit_on_their_machine():
    """The first 1,000 updates of a stored MLP-DDPG run and a stored BCDA-DDPG run (the
    reference path, stored before bcn.fused became the default) reproduce exactly."""
    for pattern in ("INP-ddpg-mlp-s0-*.json", "INP-ddpg-bcn-s0-7f8f49821f1e9d25.json"):
        path = sorted((DATA / "runs").glob(pattern))[0]
        r = replay(path, 6000)
        if not r.same_machine:
            pytest.skip(f"{path.name} ran on another CPU: its rounding may differ here")
        assert r.identical and r.compared == 12, r
