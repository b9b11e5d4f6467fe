"""Reliability: rerun a stored result, Ctrl-C a sweep, full disk, divergence, fuzzed input."""

import collections
import contextlib
import io
import json
import math
import os
import signal
import subprocess
import sys
from pathlib import Path
import time

import gymnasium as gym
import numpy as np
import psutil
import pytest
import torch
from hypothesis import HealthCheck, event, given, settings, strategies as st

import bcda
from bcda import runner, runs
from bcda.cli import main
from bcda.config import (CONFIGS, BCNConfig, Config, ConfigError, DDPGConfig, config_from_dict,
                         parse_lam, with_overrides)
from bcda.results import SpecResults, read_run
from bcda.train import RunResult, provenance

train_module = sys.modules["bcda.train"]  # `bcda.train` is the function, re-exported
cli_module = sys.modules["bcda.cli"]
QUICK = {"learning_starts": "100", "eval_every": "100", "eval_episodes": "2",
         "batch_size": "64", "hidden": "32,32"}
QUICK_ARGS = [a for k, v in QUICK.items() for a in ("--set", f"{k}={v}")]
TINY = dict(env_id="InvertedPendulum-v5", steps=300, learning_starts=100, batch_size=64,
            eval_every=100, eval_episodes=2, hidden=(32, 32), progress=False)


def _cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "bcda", *args], capture_output=True, text=True,
                          **kw)


def _main(capsys, *argv):
    rc = main(list(map(str, argv)))
    out, err = capsys.readouterr()
    return rc, out, err.strip()


def _poison_updates(monkeypatch, at: int) -> None:
    """From env step ``at`` on, every update reports a NaN critic loss."""
    make_agent = train_module.make_agent

    def make(*args, **kwargs):
        agent = make_agent(*args, **kwargs)
        update = agent.update

        def poisoned(batch, step, timer):
            info = update(batch, step, timer)
            return {**info, "critic_loss": math.nan} if step >= at else info

        agent.update = poisoned
        return agent

    monkeypatch.setattr(train_module, "make_agent", make)


# ------------------------------------------------------------------ rerun
def test_rerun_of_train_out_is_identical_and_an_edit_is_reported(tmp_path, capsys):
    out = tmp_path / "run"
    p = _cli("train", "--steps", "300", "--out", str(out), "--no-progress", *QUICK_ARGS)
    assert p.returncode == 0, p.stderr
    rc, stdout, _ = _main(capsys, "rerun", out / "run.json")
    assert rc == 0 and "identical: 3 evaluations" in stdout

    d = json.loads((out / "run.json").read_text())
    stored = d["returns"][1] + 0.5
    d["returns"][1] = stored
    d["provenance"]["versions"]["torch"] = "0.0-edited"
    (out / "run.json").write_text(json.dumps(d))
    rc, stdout, _ = _main(capsys, "rerun", out, "--no-progress")  # the directory works too
    assert rc == 1
    assert f"first mismatch at evaluation 2 of 3: stored step 200 return {stored!r}" in stdout
    assert "torch: stored '0.0-edited'" in stdout


def test_rerun_of_a_runner_file_is_verified_first(tmp_path, capsys):
    run = runs.load_spec("fig6").runs(300, 1, QUICK)[2]
    path = run.path(tmp_path)
    runs.write_result(path, bcda.train(run.config), run.key)
    rc, stdout, _ = _main(capsys, "rerun", path, "--no-progress")
    assert rc == 0 and "identical" in stdout
    d = json.loads(path.read_text())
    d["returns"][0] += 1
    path.write_text(json.dumps(d))
    rc, stdout, err = _main(capsys, "rerun", path)
    assert rc == 2 and err == f"error: {path}: checksum mismatch (file edited or corrupted)"
    assert stdout == ""


@pytest.mark.parametrize("content,msg", [
    (None, "unreadable or truncated"), ('{"schema": 1, "con', "unreadable or truncated"),
    ("[1, 2]", "not a result file"), ("5", "not a result file"),
    ('{"schema": 1}', "not a result file (missing config, returns"),
    ('{"schema": 1, "config": {}, "steps": [1], "returns": [], "returns_std": [],'
     ' "status": "ok"}', "malformed curve"),
    ('{"schema": 1, "config": {"algo": "ppo"}, "steps": [], "returns": [], '
     '"returns_std": [], "status": "ok"}', "stored config not usable here (algo: expected"),
    ('{"schema": 1, "config": {"algo": "ddpg", "warp": 9}, "steps": [], "returns": [], '
     '"returns_std": [], "status": "ok"}', "stored config not usable here"),
    ('{"key": "k", "schema": 1}', "not a result file (missing config, returns, sha256"),
])
def test_rerun_of_a_bad_file_is_one_line_with_exit_code_2(tmp_path, capsys, content, msg):
    f = tmp_path / "bad.json"
    if content is not None:
        f.write_text(content)
    rc, _, err = _main(capsys, "rerun", f)
    assert rc == 2 and msg in err and len(err.splitlines()) == 1


# ------------------------------------------------------------------ Ctrl-C during a sweep
@pytest.mark.slow  # a sweep of three processes: ~30 s CPU, 85-175 s in CI
@pytest.mark.parametrize("sig,code", [
    (signal.SIGINT, 130),
    # the same handler, by SIGTERM: in make test-long (test_reproduce stops a sweep by SIGTERM
    # in CI, and checks its checkpoints resume to the same results)
    pytest.param(signal.SIGTERM, 143, marks=pytest.mark.long)])
def test_sigint_stops_the_sweep_cleanly_and_the_same_command_resumes(tmp_path, sig, code):
    data = tmp_path / "data"
    args = [sys.executable, "-m", "bcda", "reproduce", "--only", "fig6", "--steps", "300",
            "--seeds", "2", "--workers", "2", "--no-progress", "--data", str(data), *QUICK_ARGS]
    # as from a terminal: SIGINT at its default. A background job of a non-interactive shell
    # (CI, nohup ... &) inherits SIGINT ignored, and the runner rightly keeps that.
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    runner = psutil.Process(proc.pid)
    children: set[psutil.Process] = set()
    deadline = time.time() + 120
    try:
        while time.time() < deadline and not list((data / "runs").glob("*.json")):
            children |= set(runner.children(recursive=True))
            time.sleep(0.1)
        children |= set(runner.children(recursive=True))
        os.kill(proc.pid, sig)  # the runner only, not its workers
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert len(children) >= 2  # the workers (and multiprocessing's resource tracker)
    _, alive = psutil.wait_procs(list(children), timeout=10)
    assert not alive, f"stray processes after Ctrl-C: {alive}"
    assert proc.returncode == code and "interrupted" in err and "Traceback" not in err
    files = sorted((data / "runs").iterdir())
    assert not [f for f in files if f.suffix != ".json"], files  # no temp or partial files
    assert 1 <= len(files) < 6
    for f in files:
        read_run(f)
        assert f.stem in err  # named as finished
    p = subprocess.run(args, capture_output=True, text=True)
    assert p.returncode == 0 and f"to run: {6 - len(files)} of 6" in p.stdout
    assert len(list((data / "runs").glob("*.json"))) == 6


def test_a_run_that_raises_is_reported_and_does_not_sink_the_sweep(tmp_path):
    bad = runs.Run("fig6", "bad", DDPGConfig(**{**TINY, "env_id": "NoSuchEnv-v0"}))
    (tmp_path / "logs").mkdir()
    [summary] = runner.execute([bad], tmp_path, workers=1, progress=False)
    assert summary["status"].startswith("failed (ConfigError: env_id: unknown Gymnasium id")
    assert not bad.path(tmp_path).exists()


# ------------------------------------------------------------------ full disk, bad --data
def test_full_disk_fails_before_any_run(tmp_path, monkeypatch):
    usage = collections.namedtuple("usage", "total used free")
    monkeypatch.setattr(runner.shutil, "disk_usage", lambda path: usage(2**40, 2**40 - 2**20, 2**20))
    monkeypatch.setattr(runner, "execute", lambda *a, **k: pytest.fail("a run started"))
    with pytest.raises(ConfigError, match=r"^--data: only 1 MB free on .*; need 50 MB"):
        runner.reproduce(runner.SweepOptions(tmp_path, ("fig6",), 1, 300, 1, overrides=QUICK))
    assert not list((tmp_path / "runs").iterdir())


def test_data_path_that_is_a_file_is_exit_code_2(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("")
    rc, out, err = _main(capsys, "reproduce", "--only", "fig6", "--data", f, *QUICK_ARGS)
    assert rc == 2 and err.startswith(f"error: --data: cannot write to '{f}'")
    assert len(err.splitlines()) == 1 and "to run" not in out


# ------------------------------------------------------------------ numerical failure
def test_nan_loss_marks_the_run_diverged_and_keeps_the_curve(monkeypatch):
    cfg = DDPGConfig(**TINY)
    clean = bcda.train(cfg)
    _poison_updates(monkeypatch, at=250)
    r = bcda.train(cfg)
    assert r.status == "diverged" and r.diverged_step == 250
    assert r.steps == [100, 200] and r.returns == clean.returns[:2]  # the curve so far, bitwise
    assert all(np.isfinite(r.returns + r.returns_std)) and r.timing["steps_done"] == 250


@pytest.mark.parametrize("critic", ["mlp", "bcn"])
def test_a_solver_failure_on_nonfinite_numbers_is_divergence_not_a_crash(monkeypatch, critic):
    cfg = DDPGConfig(critic=critic, **TINY)
    make_agent = train_module.make_agent

    def make(*args, **kwargs):
        agent = make_agent(*args, **kwargs)
        fit = agent.critic.fit

        def failing(obs, act, target, step):
            if step < 150:
                return fit(obs, act, target, step)
            with torch.no_grad():  # what a blown-up critic looks like to the next solve
                next(iter(agent.actor.parameters())).fill_(math.nan)
            raise RuntimeError("linalg.lstsq: Argument 4 has illegal value")

        agent.critic.fit = failing
        return agent

    monkeypatch.setattr(train_module, "make_agent", make)
    r = bcda.train(cfg)
    assert r.status == "diverged" and r.diverged_step == 150 and r.steps == [100]


def test_an_update_error_with_finite_numbers_is_a_bug_and_raises(monkeypatch):
    make_agent = train_module.make_agent

    def update(batch, step, timer):
        raise RuntimeError("mat1 and mat2 shapes cannot be multiplied")

    def make(*args, **kwargs):
        agent = make_agent(*args, **kwargs)
        agent.update = update
        return agent

    monkeypatch.setattr(train_module, "make_agent", make)
    with pytest.raises(RuntimeError, match="shapes"):
        bcda.train(DDPGConfig(**TINY))


@pytest.mark.parametrize("rule", ["default", "paper-literal"])
def test_tiny_bcn_run_with_lam_2_pow_minus_40_ends_ok_or_diverged(rule):
    cfg = with_overrides(DDPGConfig(critic="bcn", **TINY), [f"bcn.rule={rule}", "bcn.lam=2**-40"])
    r = bcda.train(cfg)
    assert r.status in ("ok", "diverged")
    assert all(np.isfinite(r.returns)) and len(r.steps) == len(r.returns)


def test_loader_keeps_a_diverged_run_as_a_row(tmp_path, monkeypatch):
    early, late, ok = runs.load_spec("fig6").runs(300, 1, QUICK)  # lam 2**-40, -30, -20
    runs.write_result(ok.path(tmp_path), bcda.train(ok.config), ok.key)
    _poison_updates(monkeypatch, at=250)
    result = bcda.train(late.config)
    runs.write_result(late.path(tmp_path), result, late.key)
    nothing = RunResult(config=early.config.to_dict(), status="diverged", diverged_step=101,
                        timing=result.timing, provenance=provenance())  # before any evaluation
    runs.write_result(early.path(tmp_path), nothing, early.key)

    res = SpecResults("fig6", tmp_path, steps=300, seeds=1, overrides=QUICK)
    rows = res.runs().set_index("variant")
    assert res.complete and len(rows) == 3
    assert rows.loc[ok.label, "status"] == "ok"
    assert rows.loc[late.label, ["status", "diverged_step"]].tolist() == ["diverged", 250]
    assert rows.loc[late.label, "final_return"] == result.returns[-1]
    assert rows.loc[early.label, "status"] == "diverged"
    assert math.isnan(rows.loc[early.label, "final_return"])
    curves = res.curves()
    assert set(curves[curves.variant == late.label].status) == {"diverged"}
    assert len(curves[curves.variant == late.label]) == 2 and early.label not in set(curves.variant)


# ------------------------------------------------------------------ fuzzed input
FIELDS = sorted({f for c in CONFIGS.values() for f in c.__dataclass_fields__} - {"bcn"})
BCN_FIELDS = sorted(f"bcn.{f}" for f in BCNConfig.__dataclass_fields__)
NUMBERISH = st.one_of(
    st.integers(-10**6, 10**12).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-1100, 1100).map(lambda n: f"2**{n}"),
    st.from_regex(r"[ +-]?[0-9_.,eE()-]{1,12}", fullmatch=True),
)
TEXT = st.one_of(st.text(max_size=40), NUMBERISH, st.sampled_from(
    ["", " ", "-", "--", "-h", "--help", "-1", "=", "a=b=c", "INP", "HCH", "ddpg", "td3", "sac",
     "bcn", "mlp", "nan", "inf", "1e999", "²", "٣", "1_000", "0x10", "True", "None", "\n",
     "bcn.lam=2**-20", "bcn.lam=__import__('os').system('id')", "steps=300", "seed=2",
     "InvertedPendulum-v2", "CartPole-v1", "Pendulum-v1", "phys2d/Pendulum-v0"]))
ASSIGNMENT = st.one_of(TEXT, st.tuples(st.sampled_from(FIELDS + BCN_FIELDS), TEXT).map("=".join))
VALUES = {  # random text, plus values that are valid more often
    "--steps": st.one_of(TEXT, st.integers(5001, 10**12).map(str)),
    "--seed": TEXT,
    "--set": st.one_of(ASSIGNMENT, st.sampled_from(FIELDS + BCN_FIELDS).map(lambda k: f"{k}=1")),
    "--env": st.one_of(TEXT, st.sampled_from(sorted(gym.registry))),
    "--algo": st.one_of(TEXT, st.sampled_from(sorted(CONFIGS))),
    "--critic": st.one_of(TEXT, st.sampled_from(["mlp", "bcn"])),
}


@settings(max_examples=150, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(arg=st.sampled_from(sorted(VALUES)).flatmap(lambda o: st.tuples(st.just(o), VALUES[o])))
def test_fuzzed_train_arguments_give_exit_code_2_or_a_valid_config(tmp_path, arg):
    option, value = arg
    calls = []

    def stub(config, stop=None):
        calls.append(config)
        return RunResult(config=config.to_dict(), timing={"cpu_s": 0.0})

    argv = ["train", "--out", str(tmp_path / "out"), "--no-progress", option, value]
    err, out = io.StringIO(), io.StringIO()
    with pytest.MonkeyPatch.context() as mp, contextlib.redirect_stderr(err), \
            contextlib.redirect_stdout(out):
        mp.setattr(cli_module, "train", stub)
        try:
            rc = main(argv)
        except SystemExit as e:  # argparse
            rc = e.code
    msg = err.getvalue().strip()
    event(f"{option}: {'reached train' if calls else f'exit {rc}'}")
    if rc == 2:
        assert not calls and msg.startswith("error: ") and len(msg.splitlines()) == 1, msg
    else:
        assert rc == 0 and len(calls) == 1 and msg == "", (rc, msg)
        config = calls[0]
        assert isinstance(config, Config) and config_from_dict(config.to_dict()) == config


@settings(max_examples=300, deadline=None)
@given(item=ASSIGNMENT)
def test_fuzzed_overrides_give_config_error_or_a_valid_config(item):
    try:
        c = with_overrides(DDPGConfig(), [item])
    except ConfigError as e:
        assert str(e) and "\n" not in str(e)
        return
    assert isinstance(c, DDPGConfig) and config_from_dict(c.to_dict()) == c


# ------------------------------------------------------------------ bad input, one line each
@pytest.mark.parametrize("args,msg", [
    (["train", "--critic", "bcn", "--set", "bcn.lam=0"], "lam: expected a finite number > 0"),
    (["train", "--critic", "bcn", "--set", "bcn.lam=nan"], "lam: expected a number or '2**-N'"),
    (["train", "--critic", "bcn", "--set", "bcn.lam=inf"], "lam: expected a number or '2**-N'"),
    (["train", "--critic", "bcn", "--set", "bcn.lam=2**"], "lam: expected a number or '2**-N'"),
    (["train", "--set", "bcn.dropout=-0.1"], "bcn.dropout: expected a rate in [0, 1)"),
    (["train", "--set", "batch_size=big"], "batch_size: expected an integer, got 'big'"),
    (["train", "--env", "InvertedPendulum-v2"], "env_id: 'InvertedPendulum-v2' cannot be made"),
    (["reproduce", "--only", "fig99"], "spec: unknown name 'fig99'; accepted: fig3"),
    (["reproduce", "--only", "fig6", "--workers", "²"], "--workers: expected an integer >= 1"),
    (["reproduce", "--only", "fig6", "--set", "env_id=InvertedPendulum-v2"], "cannot be made"),
])
def test_more_bad_input_is_one_line_with_exit_code_2(tmp_path, capsys, args, msg):
    where = ["--out", tmp_path / "x"] if args[0] == "train" else ["--data", tmp_path / "d"]
    rc, _, err = _main(capsys, *args, *where)
    assert rc == 2 and msg in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "d" / "runs").exists() or not list((tmp_path / "d" / "runs").iterdir())


def test_ray_backend_without_ray_is_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # as if ray were not installed
    monkeypatch.delitem(sys.modules, "bcda.ray_backend", raising=False)
    rc, _, err = _main(capsys, "reproduce", "--only", "fig6", "--backend", "ray",
                       "--data", tmp_path / "d")
    assert rc == 2 and "--backend ray: not available" in err and len(err.splitlines()) == 1


def test_huge_power_of_two_is_a_config_error():
    with pytest.raises(ConfigError, match="^lam: expected a finite number > 0"):
        parse_lam("2**1024")


def test_seed_beyond_numpys_range_is_a_config_error():
    with pytest.raises(ConfigError, match="^seed:"):
        DDPGConfig(seed=2**32)


def test_verify_names_a_corrupted_file_and_fails(tmp_path):
    import shutil
    import subprocess

    src = sorted((Path(__file__).resolve().parent.parent / "data" / "runs").glob("*.json"))
    if not src:
        pytest.skip("no committed result to copy")
    runs = tmp_path / "runs"
    runs.mkdir()
    shutil.copy(src[0], runs / src[0].name)
    ok = subprocess.run([sys.executable, "-m", "bcda", "verify", "--data", str(tmp_path)],
                        capture_output=True, text=True)
    assert ok.returncode == 0 and "1 of 1 result files" in ok.stdout
    f = runs / src[0].name
    f.write_text(f.read_text().replace('"status":"ok"', '"status":"diverged"'))
    bad = subprocess.run([sys.executable, "-m", "bcda", "verify", "--data", str(tmp_path)],
                         capture_output=True, text=True)
    assert bad.returncode == 1 and src[0].name in bad.stderr and "checksum" in bad.stderr
