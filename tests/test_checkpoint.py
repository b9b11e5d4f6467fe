"""Checkpoints: an interrupted run resumes where it stopped and ends as if never stopped."""

import numpy as np
import pytest
import torch

from bcda import checkpoint as ckpt
from bcda.config import DDPGConfig, SACConfig, TD3Config, with_overrides
from bcda.envs import TASKS, make_env
from bcda.train import train
from bcda.utils import ReplayBuffer

QUICK = {"env_id": "HalfCheetah-v5", "steps": 900, "learning_starts": 200, "eval_every": 100,
         "eval_episodes": 2, "batch_size": 32, "hidden": "16,16", "progress": False}


@pytest.mark.parametrize("task", list(TASKS))
def test_an_env_restored_from_its_state_steps_as_the_original(task):
    a, b = make_env(task), make_env(task)
    a.action_space.seed(0)
    a.reset(seed=0)
    b.reset(seed=99)
    for _ in range(60):  # mid-episode, with the positions before the step (rewards read them)
        if any(a.step(a.action_space.sample())[2:4]):
            a.reset()
    ckpt.restore_env(b, ckpt.env_state(a))
    for _ in range(300):
        act = a.action_space.sample()
        assert np.array_equal(act, b.action_space.sample())
        ra, rb = a.step(act), b.step(act)
        assert np.array_equal(ra[0], rb[0]) and ra[1:4] == rb[1:4]
        if any(ra[2:4]):
            assert np.array_equal(a.reset()[0], b.reset()[0])


def test_a_replay_buffer_checkpoints_its_filled_rows_only_and_samples_on():
    import pickle

    buf = ReplayBuffer(3, 1, 1000, seed=4)
    for i in range(50):
        buf.add(np.full(3, i), np.ones(1), float(i), np.full(3, i + 1), False)
    buf.sample(8)
    copy = pickle.loads(pickle.dumps(buf))
    assert len(pickle.dumps(buf)) < 5_000 and copy.obs.shape == (1000, 3)
    for x, y in zip(buf.sample(16), copy.sample(16)):
        assert torch.equal(x, y)


def _stopped_at(step: int, config, path, checkpoint_every: int) -> int:
    """Train ``config`` with a stop request at evaluation ``step``; the step it saved at."""
    def interrupt(p):
        if p.step == step:
            ckpt.request_stop()
        return False

    try:
        with pytest.raises(ckpt.CheckpointSaved) as saved:
            train(config, stop=interrupt, checkpoint=path, checkpoint_every=checkpoint_every)
    finally:
        ckpt._stop_requested = False
    return saved.value.step


@pytest.mark.parametrize("config", [DDPGConfig(critic="bcn"), TD3Config(), SACConfig(critic="bcn")],
                         ids=["bcda-ddpg", "td3", "bcda-sac"])
def test_a_run_stopped_and_resumed_from_its_checkpoint_equals_the_uninterrupted_run(config, tmp_path):
    config = with_overrides(config, QUICK)
    whole = train(config)
    path = tmp_path / "run.pt"
    # a stop request mid-episode (HalfCheetah: 1000-step episodes)
    assert _stopped_at(500, config, path, checkpoint_every=300) == 500 and path.exists()
    resumed = train(with_overrides(config, {"progress": True}), checkpoint=path,
                    checkpoint_every=300)  # a progress bar is no other config
    assert resumed.steps == whole.steps and resumed.returns == whole.returns
    assert resumed.returns_std == whole.returns_std and resumed.status == whole.status
    assert [r["step"] for r in resumed.provenance["resumed"]] == [500]
    calls = {p: v["calls"] for p, v in resumed.timing["phases"].items()}
    assert calls == {p: v["calls"] for p, v in whole.timing["phases"].items()}


def test_a_checkpoint_of_another_config_is_refused(tmp_path):
    config = with_overrides(DDPGConfig(), QUICK)
    path = tmp_path / "run.pt"
    train(with_overrides(config, {"steps": 400}), checkpoint=path, checkpoint_every=300)
    assert path.exists()  # the one at step 300 (the run's end writes none)
    with pytest.raises(ValueError, match="another config"):
        train(config, checkpoint=path)


def test_a_checkpoint_written_before_a_knob_was_added_still_resumes(tmp_path):
    """A broad-critic field added since (its stored value ``before``) is absent from an
    older checkpoint's config: it reads as that value, as in a stored result."""
    from bcda.config import BCN_ADDED_LATER

    config = with_overrides(DDPGConfig(critic="bcn"), QUICK)
    whole = train(config)
    path = tmp_path / "run.pt"
    _stopped_at(500, config, path, checkpoint_every=300)
    state = torch.load(path, weights_only=False)
    for name, old in BCN_ADDED_LATER.items():
        if state["config"]["bcn"][name] == old:  # the default is the old behaviour
            del state["config"]["bcn"][name]
    torch.save(state, path)
    assert train(config, checkpoint=path).returns == whole.returns


def test_checkpoint_every_0_saves_only_when_asked_to_stop_and_bad_values_are_refused(tmp_path):
    from bcda.config import ConfigError

    config = with_overrides(DDPGConfig(), {**QUICK, "steps": 400})
    path = tmp_path / "run.pt"
    train(config, checkpoint=path, checkpoint_every=0)
    assert not path.exists()  # with checkpoint_every=300 it holds step 300 (test above)
    assert _stopped_at(300, config, path, checkpoint_every=0) == 300 and path.exists()
    for bad in (-1, 1.5, True):
        with pytest.raises(ConfigError, match="checkpoint_every"):
            train(config, checkpoint=path, checkpoint_every=bad)


def test_the_runner_removes_a_dead_writers_temporary_checkpoint_only(tmp_path):
    import os
    import subprocess

    from bcda import runner, runs

    run = runs.load_spec("fig6").runs(10_000, 1)[0]
    saved = runs.checkpoint_path(run.path(tmp_path))
    saved.parent.mkdir(parents=True)
    dead = subprocess.Popen(["true"])
    dead.wait()
    stale = saved.with_name(f".{saved.name}.{dead.pid}.tmp")
    live = saved.with_name(f".{saved.name}.{os.getpid()}.tmp")
    stale.write_text("x")
    live.write_text("x")
    runner._remove_dead_checkpoint_writes([run], tmp_path)
    assert not stale.exists() and live.exists()
