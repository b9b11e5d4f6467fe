"""The runner: specs expand to keyed runs, shared runs are computed once, results resume."""

import functools
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bcda import costs, runner, runs
from bcda.config import ConfigError, cost_fields, rounding_fields
from bcda.train import CODE_VERSION
from bcda.results import ResultsError, SpecResults, read_run

QUICK = {"learning_starts": "100", "eval_every": "100", "eval_episodes": "2",
         "batch_size": "64", "hidden": "32,32"}
QUICK_ARGS = [a for k, v in QUICK.items() for a in ("--set", f"{k}={v}")]
# The 1,500-step sweeps test the runner (signals, checkpoints), not the BCN's cost: 100
# enhancement nodes instead of 500 halve a run's CPU time.
SMALL_BCN = ["--set", "bcn.enhancement_nodes=100"]


def _cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "bcda", *args], capture_output=True, text=True, **kw)


def _uninterrupted(args, tmp_path, n):
    """The result files of the sweep ``args`` run to its end in ``tmp_path/ref``."""
    ref = tmp_path / "ref"
    assert _cli(*args, "--data", str(ref)).returncode == 0
    files = sorted((ref / "runs").glob("*.json"))
    assert len(files) == n
    return files


def test_specs_expand_and_share_runs():
    planned = runner.plan(runs.spec_names(), 100_000, 5)
    # fig3: 7 tasks x {DDPG, BCDA-DDPG} + paper-literal BCDA-DDPG on INP and REA, 5 seeds
    assert len(planned["fig3"]) == 80 and len(planned["fig6"]) == 15 and len(planned["fig8"]) == 20
    todo, total = runner.unique_todo(planned, Path("/nonexistent"))
    # fig6 lam=2**-30 is fig3's INP BCDA-DDPG; fig7's plain arm is fig6's 2**-20; fig8
    # scheme 1 is fig3's REA BCDA-DDPG: 165 planned cells, 150 distinct runs
    assert sum(map(len, planned.values())) == 165 and total == 150 == len(todo)


def test_run_key_depends_on_semantics_only():
    a = runs.load_spec("fig6").runs(1000, 1, {"learning_starts": 100})
    b = runs.load_spec("fig6").runs(1000, 1, {"learning_starts": 100, "progress": True})
    assert [r.key for r in a] == [r.key for r in b]
    c = runs.load_spec("fig6").runs(1000, 1, {"learning_starts": 200})
    assert not {r.key for r in a} & {r.key for r in c}


def test_mlp_run_keys_ignore_broad_critic_settings():
    from bcda.config import DDPGConfig, with_overrides

    mlp = DDPGConfig(critic="mlp")
    assert runs.config_key(mlp) == runs.config_key(with_overrides(mlp, ["bcn.lam=2**-20"]))
    bcn = DDPGConfig(critic="bcn")
    assert runs.config_key(bcn) != runs.config_key(with_overrides(bcn, ["bcn.lam=2**-20"]))


def test_the_combination_of_a_single_bcn_is_not_in_its_key():
    from bcda.config import DDPGConfig, with_overrides

    one = with_overrides(DDPGConfig(critic="bcn"), ["bcn.ensemble=1"])
    assert runs.config_key(one) == runs.config_key(with_overrides(one, ["bcn.ensemble_q=median"]))
    pair = DDPGConfig(critic="bcn")
    assert runs.config_key(pair) != runs.config_key(with_overrides(pair, ["bcn.ensemble_q=median"]))


def test_a_stored_bcn_config_without_later_fields_keeps_its_key_and_its_behaviour():
    from bcda.config import DDPGConfig, config_from_dict, with_overrides

    old = with_overrides(DDPGConfig(critic="bcn"), ["bcn.ensemble=1", "bcn.actor_lr=none"])
    d = old.to_dict()
    del d["bcn"]["actor_lr"], d["bcn"]["ensemble_q"]  # as the first results stored them
    back = config_from_dict(d)
    assert back.bcn.actor_lr is None and back.policy_lr == 3e-4
    assert runs.config_key(back) == runs.config_key(old)
    assert runs.config_key(DDPGConfig(critic="bcn")) != runs.config_key(
        with_overrides(DDPGConfig(critic="bcn"), ["bcn.actor_lr=none"]))


def test_fields_added_later_enter_the_key_only_away_from_their_old_behaviour():
    from bcda.config import DDPGConfig, added_later, with_overrides

    cfg = DDPGConfig(critic="mlp")
    later = added_later(DDPGConfig)
    assert {"precision", "fused_adam", "device"} <= set(later)  # old files lack them
    old = {k: v for k, v in cfg.to_dict().items()
           if k not in later and k not in ("bcn", "progress", "threads")}
    old["code_version"] = CODE_VERSION
    import hashlib, json
    assert runs.config_key(cfg) == hashlib.sha256(
        json.dumps(old, sort_keys=True).encode()).hexdigest()[:16]
    keys = {runs.config_key(with_overrides(cfg, [o]))
            for o in ("precision=bfloat16", "fused_adam=true")}
    assert len(keys) == 2 and runs.config_key(cfg) not in keys


def test_a_new_knob_out_of_the_key_is_said_in_one_place():
    """A field declared with ``knob(key=...)`` or ``knob(before=...)`` needs no other edit:
    the run key, the reading of old files and the cost model all follow its declaration."""
    import dataclasses

    from bcda.config import BCNConfig, DDPGConfig, config_from_dict, knob

    @dataclasses.dataclass(frozen=True)
    class WithKnobs(DDPGConfig):
        verbose_log: bool = knob(False, key="never")  # display only
        new_trick: str = knob("on", before="off")  # old results ran without it

    base = DDPGConfig(critic="bcn")
    plain = WithKnobs(critic="bcn", new_trick="off")
    assert runs.config_key(plain) == runs.config_key(base)
    assert runs.config_key(dataclasses.replace(plain, verbose_log=True)) == runs.config_key(base)
    assert runs.config_key(WithKnobs(critic="bcn")) != runs.config_key(base)  # "on" computes anew

    @dataclasses.dataclass(frozen=True)
    class BCNWithKnob(BCNConfig):
        fast_path: bool = knob(True, key="rounding", cost=True)

    b = dataclasses.replace(base, bcn=BCNWithKnob())
    assert runs.config_key(b) == runs.config_key(dataclasses.replace(b, bcn=BCNWithKnob(fast_path=False)))
    assert "fast_path" in cost_fields(BCNWithKnob)
    assert "fast_path" in rounding_fields(BCNWithKnob)
    assert config_from_dict(base.to_dict()).bcn.features == "v2"
    stored = {k: v for k, v in base.to_dict().items() if k != "device"}
    stored["bcn"] = {**{k: v for k, v in stored["bcn"].items()
                        if k not in ("features", "action_windows")},
                     "feature_act": "tanh", "enh_scale": "std"}  # as every v1 file has them
    back = config_from_dict(stored)  # a file written before the two knobs: read as then
    assert back.device == "cpu" and back.bcn.features == "v1"


def test_dry_run_prints_the_plan():
    p = _cli("reproduce", "--only", "fig6,fig7", "--dry-run", "--data", "/nonexistent")
    assert p.returncode == 0
    assert p.stdout.strip().splitlines()[-1] == "to run: 20 of 20"
    assert "CPU h" in p.stdout
    todo = [line for line in p.stdout.splitlines() if line.strip().startswith("[todo]")]
    assert len(todo) == 25 and all(line.endswith(" CPU h") for line in todo)  # 5 shared


def test_runs_globs_select_runs_by_name_and_a_glob_that_matches_nothing_fails():
    every = [r.name for r in runner.plan(["fig6"], 300, 2, overrides=QUICK)["fig6"]]
    pick = [every[0], "*-s1-*"]  # a whole name (seed 0), and every seed-1 run
    got = [r.name for r in runner.plan(["fig6"], 300, 2, overrides=QUICK, runs=pick)["fig6"]]
    assert got == [n for n in every if n == pick[0] or "-s1-" in n]
    assert len(got) == 1 + len(every) // 2
    with pytest.raises(ConfigError, match="--runs: 'HUM-\\*' matches no run of fig6"):
        runner.plan(["fig6"], 300, 2, overrides=QUICK, runs=["HUM-*"])


def test_hours_starts_only_the_runs_estimated_to_end_in_time(tmp_path, monkeypatch, capsys):
    planned = runner.plan(["fig7"], 300, 1, overrides=QUICK)  # 2 runs
    todo, _ = runner.unique_todo(planned, tmp_path)
    short, long = todo
    # estimated CPU s per step: the first run 300 * 0.01 = 3 s, the second 300 * 10 s
    monkeypatch.setattr(runner, "step_cost", lambda c, d: 0.01 if c == short.config else 10.0)
    runner.check_data_dir(tmp_path)
    done = runner.execute(todo, tmp_path, workers=2, progress=False, hours=0.5)  # 1800 s
    assert [Path(d["path"]).name for d in done] == [short.path(tmp_path).name]
    assert short.path(tmp_path).exists() and not long.path(tmp_path).exists()
    err = capsys.readouterr().err
    assert "not started, estimated to end after --hours 0.5: 1 runs, ~0.8 CPU h" in err
    assert long.name in err
    with pytest.raises(ConfigError, match="--hours: only with --backend local"):
        runner.SweepOptions(tmp_path, ("fig7",), 2, 300, 1, backend="ray", hours=1.0)
    p = _cli("reproduce", "--only", "fig7", "--hours", "soon", "--dry-run")
    assert p.returncode == 2 and "--hours: expected a number of hours > 0, got 'soon'" in p.stderr


def test_checkpoint_every_is_checked_and_passed_to_every_run(tmp_path, monkeypatch):
    for bad in ("-1", "often"):
        p = _cli("reproduce", "--only", "fig7", "--checkpoint-every", bad, "--dry-run")
        assert p.returncode == 2 and "--checkpoint-every: expected an integer >= 0" in p.stderr
    with pytest.raises(ConfigError, match="--checkpoint-every: only with --backend local"):
        runner.SweepOptions(tmp_path, ("fig7",), 2, 300, 1, backend="ray", checkpoint_every=0)
    seen = []
    monkeypatch.setattr(runner, "execute", lambda *a: seen.append(a[-1]) or [])
    runner.reproduce(runner.SweepOptions(tmp_path, ("fig7",), 2, 300, 1, progress=False,
                                         overrides=QUICK, checkpoint_every=0))
    assert seen == [0]


def test_unwritable_data_dir_fails_before_any_run(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    if os.access(ro, os.W_OK):  # root ignores permissions: use a file in the way instead
        ro = tmp_path / "file"
        ro.write_text("")
    p = _cli("reproduce", "--only", "fig6", "--data", str(ro), *QUICK_ARGS)
    assert p.returncode == 2 and "--data: cannot write" in p.stderr


def test_sweep_survives_sigkill_and_resumes_to_the_same_results(tmp_path):
    args = ["reproduce", "--only", "fig6", "--steps", "300", "--seeds", "2", "--workers", "2",
            "--no-progress", *QUICK_ARGS]
    ref_files = _uninterrupted(args, tmp_path, 6)

    data = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "bcda", *args, "--data", str(data)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    deadline = time.time() + 120
    while time.time() < deadline and len(list((data / "runs").glob("*.json"))) < 1:
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)  # the runner and its workers, mid-sweep
    proc.wait()
    partial = list((data / "runs").glob("*.json"))
    assert 1 <= len(partial) < 6
    for f in partial:
        read_run(f)  # every file left behind is whole
    p = _cli(*args, "--data", str(data))
    assert p.returncode == 0 and f"to run: {6 - len(partial)} of 6" in p.stdout
    got = sorted((data / "runs").glob("*.json"))
    assert [f.name for f in got] == [f.name for f in ref_files]
    for a, b in zip(got, ref_files):
        assert json.loads(a.read_text())["returns"] == json.loads(b.read_text())["returns"]

    res = SpecResults("fig6", data, steps=300, seeds=2, overrides=QUICK)
    assert res.complete and len(res.curves()) == 6 * 3
    # a hand-edited file is detected, and the message names it
    f = got[0]
    d = json.loads(f.read_text())
    d["returns"][0] += 1
    f.write_text(json.dumps(d))
    with pytest.raises(ResultsError, match=f.name):
        SpecResults("fig6", data, steps=300, seeds=2, overrides=QUICK)
    f.write_text(f.read_text()[:100])  # truncated
    with pytest.raises(ResultsError, match="truncated"):
        read_run(f)


def test_ray_backend_runs_a_tiny_sweep_like_the_local_pool(tmp_path):
    """Two runs through a local Ray instance: the same files, bitwise the same curves."""
    args = ["reproduce", "--only", "fig4", "--critic", "mlp", "--steps", "300", "--seeds", "1",
            "--workers", "2", "--no-progress", *QUICK_ARGS]
    local, remote = tmp_path / "local", tmp_path / "ray"
    assert _cli(*args, "--data", str(local)).returncode == 0
    p = _cli(*args, "--backend", "ray", "--data", str(remote))
    assert p.returncode == 0, p.stderr[-2000:]
    assert "to run: 2 of 2" in p.stdout and "backend ray" in p.stdout
    a, b = sorted((local / "runs").glob("*.json")), sorted((remote / "runs").glob("*.json"))
    assert len(a) == 2 and [f.name for f in a] == [f.name for f in b]
    for fa, fb in zip(a, b):
        ra, rb = read_run(fa), read_run(fb)  # checksums verify
        assert ra["returns"] == rb["returns"] and ra["status"] == "ok"
    assert all((remote / "logs" / f"{f.stem}.log").read_text().startswith("start") for f in b)
    # resumable like the local pool: nothing left to run
    p = _cli(*args, "--backend", "ray", "--data", str(remote))
    assert p.returncode == 0 and "to run: 0 of 2" in p.stdout


def _rewrite(path: Path, edit) -> None:
    """Rewrite a stored result by ``edit(dict)``, with a matching checksum."""
    d = json.loads(path.read_text())
    edit(d)
    d["sha256"] = runs.checksum(d)
    path.write_text(json.dumps(d))


def _move_to_cpu(path: Path, cpu: str) -> None:
    """Rewrite a stored result as if it had been timed on ``cpu``."""
    _rewrite(path, lambda d: d["provenance"]["machine"].update(cpu=cpu))


def test_retime_trains_another_cpus_runs_again_here_for_table_ii_and_only_once(tmp_path):
    """Six INP runs (fig3's three variants, seeds 0 and 1); seed 0's are made to read as
    timed on another CPU. ``--retime`` trains those three again here, into data/retimes/ under
    the same key, with the same curve bit for bit (same machine); Table II's times then
    count two runs per arm on this CPU instead of one, and a second --retime has nothing
    to do."""
    import pandas as pd

    from bcda.tables import time_stats
    from bcda.train import cpu_name

    data = tmp_path / "data"
    args = ["reproduce", "--only", "fig3", "--tasks", "INP", "--steps", "300", "--seeds", "2",
            "--workers", "2", "--no-progress", "--data", str(data), *QUICK_ARGS]
    assert _cli(*args).returncode == 0
    stored = sorted((data / "runs").glob("*-s0-*.json"))
    assert len(stored) == 3
    for f in stored:
        _move_to_cpu(f, "Another CPU @ 1.00GHz")
    p = _cli(*args, "--retime", "--dry-run")
    assert f"to retime on this CPU ({cpu_name()}): 3 of 6 stored runs" in p.stdout, p.stdout
    assert _cli(*args, "--retime", "--backend", "ray").returncode != 0  # not this CPU's
    p = _cli(*args, "--retime")
    assert p.returncode == 0, p.stderr[-2000:]
    retimed = sorted((data / runs.RETIMES).glob("*.json"))
    assert [f.name for f in retimed] == [f"{f.stem}@{runs.cpu_slug(cpu_name())}.json"
                                        for f in stored]
    for f, orig in zip(retimed, stored):
        d, o = read_run(f), read_run(orig)
        assert d["key"] == o["key"] and d["provenance"]["machine"]["cpu"] == cpu_name()
        assert d["returns"] == o["returns"]  # the run itself, trained again
    assert "to retime on this CPU" in _cli(*args, "--retime").stdout.splitlines()[0]
    assert ": 0 of 6 stored runs" in _cli(*args, "--retime").stdout
    assert "9 of 9 result files" in _cli("verify", "--data", str(data)).stdout

    res = SpecResults("fig3", data, steps=300, seeds=2, tasks=["INP"], overrides=QUICK)
    table, retimes = res.runs(), res.retimes()
    assert len(table) == 6 and not table["retime"].any()
    assert len(retimes) == 3 and retimes["retime"].all() and set(retimes["seed"]) == {0}
    assert retimes["same_curve"].all()
    without = time_stats(table).set_index("variant")
    with_ = time_stats(table, retimes=retimes).set_index("variant")
    assert without["ok"].tolist() == [1] * 3 and without["other_cpu"].tolist() == [1] * 3
    assert with_["ok"].tolist() == [2] * 3 and with_["retimed"].tolist() == [1] * 3
    assert with_["other_cpu"].tolist() == [0] * 3 and set(with_["cpu"]) == {cpu_name()}
    # the Table II notebook times on this CPU and lists each retime beside its stored run
    out = tmp_path / "art"
    nb = Path(__file__).resolve().parent.parent / "notebooks" / "table2_training_time.ipynb"
    p = subprocess.run([sys.executable, "-m", "papermill", "--no-progress-bar", str(nb),
                        str(tmp_path / "t2.ipynb"), "-p", "data_dir", str(data), "-p", "out_dir",
                        str(out), "-p", "steps", "300", "-p", "seeds", "2", "-y",
                        json.dumps({"overrides": QUICK, "tasks": ["INP"]})],
                       capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert p.returncode == 0, p.stderr[-3000:]
    t2 = pd.read_csv(out / "table2.csv", index_col=0)
    assert t2.loc["INP", "DDPG retimed"] == 1 and t2.loc["INP", "timed on"] == cpu_name()
    listed = pd.read_csv(out / "table2_retimes.csv")
    assert len(listed) == 3 and listed["same curve"].all()
    assert set(listed["stored on"]) == {"Another CPU @ 1.00GHz"}
    # a name of another CPU model gets another file name, whatever its punctuation
    slugs = {runs.cpu_slug(c) for c in ("Intel(R) Xeon(R) Processor",
                                      "Intel(R) Xeon(R) Processor @ 2.00GHz",
                                      "Intel Xeon Processor @ 2.00GHz")}
    assert len(slugs) == 3 and all(s.replace("-", "").replace(".", "").isalnum() for s in slugs)


def test_rules_study_runs_by_name_only_and_its_table_reads_the_runs(tmp_path):
    from bcda.studies import MLP_LABEL, rules_table

    assert "rules" not in runs.spec_names() and "rules" in runs.study_names()
    planned = runner.plan(["rules"], 300, 1, overrides=QUICK, tasks=["INP"])
    assert [r.label for r in planned["rules"]] == [
        MLP_LABEL, "BCDA-DDPG (default)", "BCDA-DDPG (one BCN, actor lr 3e-4)",
        "BCDA-DDPG (paper-literal)"]
    todo, _ = runner.unique_todo(planned, tmp_path)
    runner.check_data_dir(tmp_path)
    assert all(r["status"] in ("ok", "diverged")
               for r in runner.execute(todo, tmp_path, workers=2, progress=False))
    t = rules_table(tmp_path, steps=300, seeds=1, overrides=QUICK)
    inp = t.loc["INP"]
    assert (inp["seeds"] + inp["diverged"]).tolist() == [1, 1, 1, 1]
    assert inp["ms/step"].gt(0).all() and inp["critic ms/update"].gt(0).all()
    assert t.loc["REA", "seeds"].eq(0).all()  # not run: empty, not an error


def test_rules_by_task_puts_each_rules_final_and_best_under_its_task():
    from bcda.studies import rules_by_task

    rows = [("INP", "MLP", 3, 0, 1000.0, 1000.0), ("INP", "pair", 3, 0, 674.1, 112.8),
            ("INP", "literal", 1, 2, 54.0, 2.0), ("REA", "MLP", 3, 0, -3.4, -5.2),
            ("REA", "pair", 0, 0, np.nan, np.nan), ("REA", "literal", 3, 0, -10.8, -99.2)]
    t = pd.DataFrame(rows, columns=["task", "variant", "seeds", "diverged",
                                    "max average return", "final return"])
    got = rules_by_task(t.set_index(["task", "variant"]))
    assert list(got.index) == ["MLP", "pair", "literal"] and list(got.columns) == ["INP", "REA"]
    assert got.loc["pair", "INP"] == "112.8 (best 674.1)"
    assert got.loc["literal", "INP"] == "2.0 (best 54.0), 1 seed, 2 diverged"
    assert pd.isna(got.loc["pair", "REA"])  # not run there
    assert got.loc["MLP", "INP"] == "1,000.0 (best 1,000.0)"


def test_rules_facts_read_each_number_from_its_task_and_rule():
    from bcda.studies import MLP_LABEL, rules_facts

    rules = ["BCDA-DDPG (default)", "BCDA-DDPG (one BCN, actor lr 3e-4)", "BCDA-DDPG (paper-literal)"]
    rows = [(t, v, 10.0 * i + j, 100.0 * i + j, 1000.0 * i + j, 2.0 + j)
            for i, t in enumerate(["INP", "REA", "HCH"]) for j, v in enumerate([MLP_LABEL] + rules)]
    t = pd.DataFrame(rows, columns=["task", "variant", "max average return", "final return",
                                    "best run", "critic ms/update"]).set_index(["task", "variant"])
    got = rules_facts(t)
    assert got["rules_REA_best_broad"] == 13 and got["rules_REA_best_mlp"] == 10
    assert (got["rules_REA_final_low"], got["rules_REA_final_high"]) == (101, 103)
    assert (got["rules_HCH_best_default"], got["rules_HCH_best_mlp"]) == (21, 20)
    assert got["rules_HCH_literal_best_run"] == 2003
    assert (got["rules_cost_pair"], got["rules_cost_one_bcn"], got["rules_cost_literal"]) == (
        1.5, 2.0, 2.5)


def test_step_cost_of_a_broad_critic_scales_its_critic_phase_with_the_ensemble(tmp_path):
    from bcda.config import DDPGConfig, with_overrides

    one = with_overrides(DDPGConfig(critic="bcn"), ["bcn.ensemble=1"])
    run = runs.Run("x", "one", one)
    path = run.path(tmp_path)
    path.parent.mkdir(parents=True)
    path.write_text(json.dumps({"config": one.to_dict(), "timing": {
        "cpu_s": 100.0, "steps_done": 1000, "phases": {"critic": {"cpu_s": 40.0}}}}))
    assert costs.step_cost(one, tmp_path) == pytest.approx(0.1)
    five = with_overrides(one, ["bcn.ensemble=5"])
    assert costs.step_cost(five, tmp_path) == pytest.approx((100 + 4 * 40) / 1000)
    # a stored run of the same ensemble size is its price, not the rescaled one's
    stored = with_overrides(five, ["bcn.dropout=0.2"])
    runs.Run("x", "five", stored).path(tmp_path).write_text(json.dumps({
        "config": stored.to_dict(), "timing": {
            "cpu_s": 200.0, "steps_done": 1000, "phases": {"critic": {"cpu_s": 100.0}}}}))
    assert costs.step_cost(five, tmp_path) == pytest.approx(0.2)  # not the rescaled run's 0.26
    assert costs.step_cost(one, tmp_path) == pytest.approx(0.1)


def test_step_cost_of_a_broad_critic_prefers_stored_runs_of_its_shape(tmp_path):
    from bcda.config import DDPGConfig, with_overrides

    pair = DDPGConfig(env_id="Reacher-v5", critic="bcn")
    il = with_overrides(pair, ["bcn.il=fixed", "bcn.il_enhancement_nodes=300"])
    for i, (config, cpu_s) in enumerate([(il, 300.0), (il, 310.0), (il, 320.0)]):
        path = runs.Run("x", f"il{i}", with_overrides(config, [f"seed={i}"])).path(tmp_path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({"config": with_overrides(config, [f"seed={i}"]).to_dict(),
                                    "timing": {"cpu_s": cpu_s, "steps_done": 1000,
                                               "phases": {"critic": {"cpu_s": 1.0}}}}))
    # no pair stored: priced from the task's IL runs (the median), not from nothing
    assert costs.step_cost(pair, tmp_path) == pytest.approx(0.31)
    lam = with_overrides(pair, ["bcn.lam=2**-20"])  # lam does not change the shape
    path = runs.Run("x", "pair", lam).path(tmp_path)
    path.write_text(json.dumps({"config": lam.to_dict(), "timing": {
        "cpu_s": 100.0, "steps_done": 1000, "phases": {"critic": {"cpu_s": 1.0}}}}))
    assert costs.step_cost(pair, tmp_path) == pytest.approx(0.1)  # its own shape, though outvoted
    assert costs.step_cost(il, tmp_path) == pytest.approx(0.31)


def test_step_cost_of_an_unrun_broad_critic_task_is_its_mlp_cost_times_the_bench_ratio(tmp_path):
    from bcda.config import DDPGConfig, with_overrides

    mlp = DDPGConfig(env_id="Ant-v5")
    run = runs.Run("x", "mlp", mlp)
    path = run.path(tmp_path)
    path.parent.mkdir(parents=True)
    path.write_text(json.dumps({"config": mlp.to_dict(), "timing": {
        "cpu_s": 10.0, "steps_done": 1000, "phases": {"critic": {"cpu_s": 4.0}}}}))
    pair = DDPGConfig(env_id="Ant-v5", critic="bcn")
    one = with_overrides(pair, ["bcn.ensemble=1"])
    assert costs.step_cost(pair, tmp_path) == pytest.approx(0.01)  # no benchmark: the MLP cost
    bench = tmp_path / costs.BENCH_STEPS
    bench.parent.mkdir(parents=True)
    bench.write_text("task,variant,step_ms\nANT,DDPG,10\nANT,BCDA-DDPG (default),30\n"
                     "ANT,BCDA-DDPG (one BCN),18\nHCH,DDPG,1\n")
    assert costs.step_cost(pair, tmp_path) == pytest.approx(0.03)
    assert costs.step_cost(one, tmp_path) == pytest.approx(0.018)
    hch = DDPGConfig(env_id="HalfCheetah-v5", critic="bcn")  # no rows: the default MLP cost
    assert costs.step_cost(hch, tmp_path) == pytest.approx(costs.DEFAULT_STEP_COST["ddpg"])
    with bench.open("a") as f:  # an unrun MLP task: the default scaled by the task's DDPG row
        f.write("INP,DDPG,0.5\nHCH,BCDA-DDPG (default),3\n")
    assert costs.step_cost(DDPGConfig(env_id="HalfCheetah-v5"), tmp_path) == pytest.approx(
        2 * costs.DEFAULT_STEP_COST["ddpg"])
    assert costs.step_cost(hch, tmp_path) == pytest.approx(6 * costs.DEFAULT_STEP_COST["ddpg"])


def _store_timing(data, config, cpu_s, name, critic_s=1.0, actor_s=0.0):
    """A stored run of ``config`` with only its timing: 1000 steps, its CPU and phases."""
    path = runs.Run("x", name, config).path(data)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"config": config.to_dict(), "timing": {
        "cpu_s": cpu_s, "steps_done": 1000,
        "phases": {"critic": {"cpu_s": critic_s}, "actor": {"cpu_s": actor_s}}}}))


def test_step_cost_of_an_unrun_broad_critic_carries_its_algorithms_update_over(tmp_path):
    """A broad critic's update costs about the same on every task, the env and evaluation
    differ: BCDA-TD3 on Humanoid is HalfCheetah's BCDA-TD3 cost plus what Humanoid's TD3
    runs spend outside their updates minus what HalfCheetah's do, not a ratio to the MLP
    cost (which scales the broad critic's update with Humanoid's env)."""
    from bcda.config import TD3Config

    store = functools.partial(_store_timing, tmp_path)
    store(TD3Config(env_id="HalfCheetah-v5"), 10.0, "hch-mlp", critic_s=4.0, actor_s=2.0)
    store(TD3Config(env_id="HalfCheetah-v5", critic="bcn"), 20.0, "hch-bcn")
    store(TD3Config(env_id="Humanoid-v5"), 15.0, "hum-mlp", critic_s=6.0, actor_s=3.0)
    hum = TD3Config(env_id="Humanoid-v5", critic="bcn")
    # 20 ms + (15 - 9) - (10 - 6) ms: Humanoid's env and evaluation cost 2 ms more a step
    assert costs.measured_shift(hum, tmp_path) == pytest.approx(0.022)
    assert costs.step_cost(hum, tmp_path) == pytest.approx(0.022)
    bench = tmp_path / costs.BENCH_STEPS  # the benchmark's DDPG pair does not override it
    bench.parent.mkdir(parents=True)
    bench.write_text("task,variant,step_ms\nHCH,DDPG,10\nHCH,BCDA-DDPG (default),30\n"
                     "HUM,DDPG,10\nHUM,BCDA-DDPG (default),33\n")
    assert costs.step_cost(hum, tmp_path) == pytest.approx(0.022)
    il = TD3Config(env_id="Humanoid-v5", critic="bcn", bcn=replace(hum.bcn, il="fixed", il_enhancement_nodes=100))
    assert costs.measured_shift(il, tmp_path) is None  # no stored run of its shape elsewhere
    assert costs.step_cost(il, tmp_path) == pytest.approx(0.015 * 3.3)


def test_a_broad_critic_is_not_priced_from_runs_of_another_construction(tmp_path):
    """The v1 runs stay in data/runs (archived under their own spec): an unrun v2 cell of a
    task is priced as an unrun task, not from its cheaper v1 runs."""
    from bcda.config import TD3Config, with_overrides

    store = functools.partial(_store_timing, tmp_path)
    v2 = TD3Config(env_id="Humanoid-v5", critic="bcn")
    assert v2.bcn.features == "v2"
    store(with_overrides(v2, ["bcn.features=v1", "bcn.action_windows=0"]), 5.0, "hum-v1")
    store(TD3Config(env_id="Humanoid-v5"), 15.0, "hum-mlp")
    assert costs.step_cost(v2, tmp_path) == pytest.approx(0.015)  # the MLP cost, no ratio known
    store(v2, 40.0, "hum-v2")
    assert costs.step_cost(v2, tmp_path) == pytest.approx(0.040)


def test_protocol_cost_uses_measured_time_where_a_run_is_stored(tmp_path):
    empty = costs.protocol_cost(tmp_path)
    assert len(empty) == empty["run"].nunique() == 150 and not empty["stored"].any()
    assert (empty["cpu_s"] > 0).all()
    first = runs.load_spec("fig3").runs()[0]
    path = first.path(tmp_path)
    path.parent.mkdir(parents=True)
    path.write_text(json.dumps({"timing": {"cpu_s": 123.0, "steps_done": 100_000}}))
    cost = costs.protocol_cost(tmp_path).set_index("run")
    assert cost.loc[first.name, "stored"] and cost.loc[first.name, "cpu_s"] == 123.0
    assert cost["stored"].sum() == 1


def test_cost_table_counts_a_run_two_specs_share_once_and_names_its_malloc(tmp_path):
    from bcda.results import cost_table
    from bcda.train import RunResult, provenance

    planned = runner.plan(["fig3", "fig6"], 100_000, 1)
    shared = next(r for r in planned["fig6"] if r.label == "lam=2**-30")  # fig3's INP BCDA
    mlp = next(r for r in planned["fig3"] if r.name.startswith("INP-ddpg-mlp"))
    for run, cpu_s, alloc in ((shared, 3600.0, "keep freed"), (mlp, 720.0, None)):
        timing = {"cpu_s": cpu_s, "wall_s": cpu_s, "steps_done": 100_000,
                  "phases": {"critic": {"cpu_s": 1.0, "calls": 1}}}
        if alloc:
            timing["allocator"] = alloc
        res = RunResult(config=run.config.to_dict(), steps=[100_000], returns=[1.0],
                        returns_std=[0.0], timing=timing, provenance=provenance())
        runs.write_result(run.path(tmp_path), res, run.key)
    t = cost_table(tmp_path, seeds=1).set_index(["task", "variant"])
    assert len(t) == 2 and t["runs"].tolist() == [1, 1]
    assert t.loc[("INP", "fig3: BCDA-DDPG"), "cpu_h"] == 1.0
    assert t.loc[("INP", "fig3: BCDA-DDPG"), "allocator"] == "keep freed"
    assert t.loc[("INP", "fig3: DDPG"), "ms_step"] == pytest.approx(7.2)
    assert t.loc[("INP", "fig3: DDPG"), "allocator"] == "default"


def _store_timed(run, cpu: str, cpu_s: float, data, retime: bool = False) -> None:
    """Store ``run`` as a finished 100k-step run of ``cpu_s`` CPU seconds on ``cpu`` (with
    ``retime``, as its retime on ``cpu``)."""
    from bcda.train import RunResult, provenance

    timing = {"cpu_s": cpu_s, "wall_s": cpu_s, "steps_done": 100_000,
              "phases": {"critic": {"cpu_s": 1.0, "calls": 1}}}
    prov = provenance()
    prov = {**prov, "machine": {**prov["machine"], "cpu": cpu}}
    res = RunResult(config=run.config.to_dict(), steps=[100_000], returns=[1.0],
                    returns_std=[0.0], timing=timing, provenance=prov)
    path = runs.Retime(run.spec, run.label, run.config, cpu).path(data) if retime else run.path(data)
    runs.write_result(path, res, run.key)


def test_a_retime_is_a_timing_of_its_cpu_in_prices_factors_and_the_cost_table(tmp_path):
    """REA DDPG seed 0, stored on another CPU at 20 ms a step, is retimed here at 8 ms."""
    from bcda.results import cost_table
    from bcda.train import cpu_name

    rea = runner.plan(["fig3"], 100_000, 2, critic="mlp", tasks=["REA"])["fig3"]
    _store_timed(rea[0], "another CPU", 2000.0, tmp_path)
    _store_timed(rea[0], cpu_name(), 800.0, tmp_path, retime=True)
    assert costs.cpu_factors(tmp_path) == {"another CPU": (pytest.approx(0.4), 1)}
    assert costs.step_cost(rea[1].config, tmp_path) == pytest.approx(0.008)
    assert costs.step_cost(rea[1].config, tmp_path, "another CPU") == pytest.approx(0.020)
    t = cost_table(tmp_path, seeds=2).set_index(["task", "variant", "cpu"])
    assert t.loc[("REA", "fig3: DDPG", cpu_name()), ["runs", "retimed"]].tolist() == [0, 1]
    assert t.loc[("REA", "fig3: DDPG", "another CPU"), ["runs", "retimed"]].tolist() == [1, 0]
    assert t.loc[("REA", "fig3: DDPG", cpu_name()), "cpu_h"] == pytest.approx(800 / 3600)
    todo, stored = runner.retime_todo(runner.plan(["fig3"], 100_000, 2, critic="mlp", tasks=["REA"]),
                                  tmp_path)
    assert todo == [] and stored == 1  # retimed here already


def test_the_loader_refuses_runs_or_retimes_of_mixed_package_versions_naming_the_files(tmp_path):
    from bcda.train import cpu_name

    inp = runner.plan(["fig3"], 100_000, 2, critic="mlp", tasks=["INP"])["fig3"]
    _store_timed(inp[0], "another CPU", 720.0, tmp_path)
    _store_timed(inp[1], "another CPU", 720.0, tmp_path)
    _store_timed(inp[1], cpu_name(), 300.0, tmp_path, retime=True)
    load = lambda: SpecResults("fig3", tmp_path, seeds=2, tasks=["INP"])  # noqa: E731
    assert len(load().runs()) == 2 and len(load().retimes()) == 1
    retime = next((tmp_path / runs.RETIMES).glob("*.json"))
    _rewrite(retime, lambda d: d["provenance"]["versions"].update(torch="2.0.0"))
    with pytest.raises(ResultsError, match="mixed torch versions: .* has 2.0.0") as e:
        load()
    assert retime.name in str(e.value) and inp[0].path(tmp_path).name in str(e.value)
    retime.unlink()
    _rewrite(inp[1].path(tmp_path), lambda d: d["provenance"]["versions"].update(mujoco="0.1"))
    with pytest.raises(ResultsError, match=f"mixed mujoco versions: .*{inp[1].path(tmp_path).name}"):
        load()


def test_run_costs_are_those_of_this_cpu_where_it_has_runs_and_one_row_per_cpu(tmp_path):
    from bcda.results import cost_table
    from bcda.train import cpu_name

    planned = runner.plan(["fig3"], 100_000, 2, critic="mlp", tasks=["INP"])["fig3"]
    for run, cpu, cpu_s in zip(planned, (cpu_name(), "another CPU"), (720.0, 1800.0)):
        _store_timed(run, cpu, cpu_s, tmp_path)
    assert costs.step_cost(planned[0].config, tmp_path) == pytest.approx(0.0072)  # not 0.0126
    t = cost_table(tmp_path, seeds=2).set_index(["task", "variant", "cpu"])
    assert t.loc[("INP", "fig3: DDPG", cpu_name()), "cpu_h"] == 0.2
    assert t.loc[("INP", "fig3: DDPG", "another CPU"), "cpu_h"] == 0.5
    planned[0].path(tmp_path).unlink()  # no run of this CPU: the others price it
    assert costs.step_cost(planned[0].config, tmp_path) == pytest.approx(0.018)


def test_another_cpus_run_is_priced_by_the_factor_measured_on_configs_both_cpus_ran(tmp_path):
    """INP DDPG seed 0 is stored on this CPU at 7.2 ms a step and seed 1 on another at 18
    ms: this CPU takes 0.4 of the other's time. REA DDPG, stored on the other CPU only (at
    20 ms), is then priced at 8 ms here, not 20."""
    from bcda.train import cpu_name

    planned = runner.plan(["fig3"], 100_000, 2, critic="mlp", tasks=["INP", "REA"])["fig3"]
    inp = [r for r in planned if r.config.env_id.startswith("InvertedPendulum")]
    rea = [r for r in planned if r.config.env_id.startswith("Reacher")]
    _store_timed(inp[0], cpu_name(), 720.0, tmp_path)
    _store_timed(rea[0], "another CPU", 2000.0, tmp_path)
    assert costs.cpu_factors(tmp_path) == {}  # no config (seed aside) on both CPUs
    assert costs.step_cost(rea[1].config, tmp_path) == pytest.approx(0.020)
    _store_timed(inp[1], "another CPU", 1800.0, tmp_path)  # INP DDPG's config, seed 1, there
    assert costs.cpu_factors(tmp_path) == {"another CPU": (pytest.approx(0.4), 1)}
    # stored before fields were added (no precision, fused_adam; an older bcn block, which
    # an MLP run ignores): still the same config, as its key says
    _rewrite(inp[1].path(tmp_path), lambda d: (d["config"].pop("precision"),
                                               d["config"].pop("fused_adam"),
                                               d["config"]["bcn"].pop("ensemble_q"),
                                               d["config"]["bcn"].update(ensemble=1)))
    assert costs.cpu_factors(tmp_path) == {"another CPU": (pytest.approx(0.4), 1)}
    assert costs.step_cost(rea[1].config, tmp_path) == pytest.approx(0.008)
    assert costs.step_cost(inp[0].config, tmp_path) == pytest.approx(0.0072)  # its own, here
    # priced for the other CPU, as the book's projection is (reference_cpu: the most runs)
    assert costs.reference_cpu(tmp_path) == "another CPU"
    assert costs.step_cost(inp[0].config, tmp_path, "another CPU") == pytest.approx(0.018)
    assert costs.step_cost(rea[1].config, tmp_path, "another CPU") == pytest.approx(0.020)


def test_a_stored_reference_path_run_stands_for_the_specs_fused_run(tmp_path):
    """bcn.fused changes the rounding only (like threads): the protocol's runs take the fused
    path, and a run stored on the reference path is found, skipped and named as such."""
    from bcda.config import with_overrides
    from bcda.results import cost_table
    from bcda.train import RunResult, provenance

    planned = runner.plan(["fig3"], 100_000, 1, critic="bcn", tasks=["INP"])
    run = next(r for r in planned["fig3"] if r.label == "BCDA-DDPG")
    assert run.config.bcn.fused
    reference = with_overrides(run.config, ["bcn.fused=false"])
    timing = {"cpu_s": 3600.0, "wall_s": 3600.0, "steps_done": 100_000,
              "phases": {"critic": {"cpu_s": 1.0, "calls": 1}}}
    res = RunResult(config=reference.to_dict(), steps=[100_000], returns=[1.0],
                    returns_std=[0.0], timing=timing, provenance=provenance())
    runs.write_result(run.path(tmp_path), res, run.key)
    todo, total = runner.unique_todo(planned, tmp_path)
    assert run.key not in {r.key for r in todo} and len(todo) == total - 1
    stored = SpecResults("fig3", tmp_path, seeds=1).runs().set_index("variant")
    assert stored.loc["BCDA-DDPG", "bcn_path"] == "reference"
    t = cost_table(tmp_path, seeds=1).set_index(["task", "variant"])
    assert t.loc[("INP", "fig3: BCDA-DDPG"), "bcn_path"] == "reference"


def test_step_cost_of_a_fused_broad_critic_falls_back_to_its_shape_on_the_reference_path(tmp_path):
    from bcda.config import DDPGConfig, with_overrides

    pair = DDPGConfig(env_id="Reacher-v5", critic="bcn")
    il = with_overrides(pair, ["bcn.il=fixed", "bcn.il_enhancement_nodes=300"])
    for i, (config, cpu_s) in enumerate([(pair, 100.0), (pair, 110.0),
                                         (with_overrides(il, ["bcn.fused=false"]), 300.0)]):
        config = with_overrides(config, [f"seed={i}"])
        path = runs.Run("x", f"r{i}", config).path(tmp_path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({"config": config.to_dict(), "timing": {
            "cpu_s": cpu_s, "steps_done": 1000, "phases": {"critic": {"cpu_s": 1.0}}}}))
    # no fused IL run: its reference-path twin prices it, not the task's other (fused) shape
    assert costs.step_cost(il, tmp_path) == pytest.approx(0.3)
    assert costs.step_cost(pair, tmp_path) == pytest.approx(0.11)


def test_a_fused_run_priced_from_a_reference_path_run_gets_the_benchmarks_speedup(tmp_path):
    from bcda.config import DDPGConfig, with_overrides

    fused = DDPGConfig(env_id="HalfCheetah-v5", critic="bcn")
    reference = with_overrides(fused, ["bcn.fused=false"])
    path = runs.Run("x", "ref", reference).path(tmp_path)
    path.parent.mkdir(parents=True)
    path.write_text(json.dumps({"config": reference.to_dict(), "timing": {
        "cpu_s": 30.0, "steps_done": 1000,
        "phases": {"critic": {"cpu_s": 12.0}, "actor": {"cpu_s": 6.0}}}}))
    assert costs.step_cost(fused, tmp_path) == pytest.approx(0.030)  # no benchmark: as stored
    bench = tmp_path / costs.BENCH_FUSED
    bench.parent.mkdir(parents=True)
    bench.write_text("task,option,critic_ms,actor_ms,ms,speedup\nHCH,reference,1,1,30,1\n"
                     "HCH,fused,1,1,20,1.5\nINP,reference,1,1,24,1\nINP,fused,1,1,20,1.2\n")
    assert costs.fused_speedup(tmp_path, "HCH") == pytest.approx(1.5)
    assert costs.fused_speedup(tmp_path, "ANT") == pytest.approx(1.2)  # unmeasured: the smallest
    assert costs.step_cost(fused, tmp_path) == pytest.approx((30 - 18 + 18 / 1.5) / 1000)
    assert costs.step_cost(reference, tmp_path) == pytest.approx(0.030)  # its own path, as stored
    literal = with_overrides(fused, ["bcn.rule=paper-literal"])  # a batch fit: no speed-up,
    assert costs.step_cost(literal, tmp_path) == pytest.approx((30 - 12 / 2) / 1000)  # one BCN


@pytest.mark.slow
def test_a_drain_that_arrives_while_a_worker_starts_is_handled_after_not_lost(tmp_path,
                                                                               monkeypatch, capsys):
    """SIGUSR1 sent while the runner submits a run (and spawns its worker): it is blocked
    there, not ignored, so it is handled as the submit returns: that run finishes and the
    other two do not start. (Ignored during the submit, it was lost and all three ran.)"""
    from concurrent.futures import ProcessPoolExecutor

    submit, sent = ProcessPoolExecutor.submit, []

    def submit_during_a_drain(self, *args, **kwargs):
        if not sent:
            sent.append(os.kill(os.getpid(), runner.DRAIN))
        return submit(self, *args, **kwargs)

    monkeypatch.setattr(ProcessPoolExecutor, "submit", submit_during_a_drain)
    todo = runner.plan(["fig6"], 300, 1, overrides=QUICK)["fig6"]
    assert len(todo) == 3
    (tmp_path / "logs").mkdir()
    done = runner.execute(todo, tmp_path, workers=1, progress=False)
    err = capsys.readouterr().err
    assert sent and "draining: 1 runs in progress finish, 2 will not start" in err
    assert "not started, drained by SIGUSR1: 2 runs" in err
    assert [d["status"] for d in done] == ["ok"] and len(list((tmp_path / "runs").glob("*.json"))) == 1


@pytest.mark.slow
def test_sigusr1_drains_a_sweep_the_run_in_progress_finishes_and_no_other_starts(tmp_path):
    data = tmp_path / "drained"
    args = ["reproduce", "--only", "fig6", "--steps", "1500", "--seeds", "1", "--workers", "1",
            "--no-progress", *QUICK_ARGS, *SMALL_BCN, "--data", str(data)]
    # its own session: the drain goes to the whole group, as `kill -USR1 -PGID` would send it,
    # so a worker that did not ignore SIGUSR1 would die of it and fail its run
    proc = subprocess.Popen([sys.executable, "-m", "bcda", *args], start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 180
    while time.time() < deadline and not any(
            "step 300 " in f.read_text() for f in (data / "logs").glob("*.log")):
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGUSR1)
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    assert "draining: 1 runs in progress finish, 2 will not start" in err
    assert "not started, drained by SIGUSR1: 2 runs" in err
    assert "finished 1 runs; 0 not ok" in out
    stored = list((data / "runs").glob("*.json"))
    assert len(stored) == 1 and len(list((data / "logs").glob("*.log"))) == 1
    result = json.loads(stored[0].read_text())
    assert result["status"] == "ok" and result["steps"][-1] == 1500  # whole, not cut short
    assert "resumed" not in result["provenance"] and not list((data / "checkpoints").glob("*"))
    plan = _cli(*args, "--dry-run").stdout
    assert plan.strip().splitlines()[-1] == "to run: 2 of 3"


@pytest.mark.slow
def test_a_sweep_stopped_by_sigterm_checkpoints_its_runs_and_resumes_them_to_the_same_results(tmp_path):
    args = ["reproduce", "--only", "fig6", "--steps", "1500", "--seeds", "1", "--workers", "2",
            "--no-progress", *QUICK_ARGS, *SMALL_BCN]
    ref_files = _uninterrupted(args, tmp_path, 3)
    assert not list((tmp_path / "ref" / "checkpoints").glob("*"))

    data = tmp_path / "stopped"
    proc = subprocess.Popen([sys.executable, "-m", "bcda", *args, "--data", str(data)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)

    def mid_run() -> bool:  # a run past its first evaluations after learning starts
        return any("step 600 " in f.read_text() for f in (data / "logs").glob("*.log"))

    deadline = time.time() + 180
    while time.time() < deadline and not mid_run():
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)  # the runner only: it stops its workers
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143 and "checkpointed in" in err
    paused = list((data / "checkpoints").glob("*.pt"))
    assert paused and not list((data / "checkpoints").glob("*.tmp"))
    assert len(list((data / "runs").glob("*.json"))) + len(paused) <= 3
    plan = _cli(*args, "--data", str(data), "--dry-run").stdout
    assert plan.count("(checkpointed)") == len(paused)
    assert _cli(*args, "--data", str(data)).returncode == 0
    got = sorted((data / "runs").glob("*.json"))
    assert [f.name for f in got] == [f.name for f in ref_files]
    resumed = 0
    for a, b in zip(got, ref_files):
        da, db = json.loads(a.read_text()), json.loads(b.read_text())
        assert da["returns"] == db["returns"] and da["steps"] == db["steps"]
        resumed += "resumed" in da["provenance"]
    assert resumed == len(paused) and not list((data / "checkpoints").glob("*.pt"))
