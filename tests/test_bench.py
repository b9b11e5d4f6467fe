"""The benchmark: every phase timed, the scaling curves mark the BCN's own ridge form."""

import numpy as np
import pandas as pd
import pytest

from bcda import bench


def test_bench_times_every_update_phase_of_every_variant():
    frame = bench.bench_updates("INP", batch_size=32, reps=3, warmup=1)
    assert set(frame["critic"]) == {"mlp", "bcn"} and set(frame["algo"]) == {"ddpg", "td3", "sac"}
    assert {"critic", "actor", "target"} <= set(frame["phase"])
    assert (frame["ms"] > 0).all() and (frame["median_ms"] > 0).all()
    r = bench.ratios(frame)
    np.testing.assert_allclose(r["bcn/mlp"], r["bcn"] / r["mlp"])


def test_scaling_times_both_ridge_forms_and_marks_the_automatic_choice():
    f = bench.scaling("INP", nodes=(50, 600), batches=(64, 1024), widths=(32,), reps=2)
    assert (f["ms"] > 0).all()
    bcn = f[f["kind"] != "mlp-width"]
    for (kind, x), g in bcn.groupby(["kind", "x"]):
        assert sorted(g["form"]) == ["dual", "primal"] and g["auto"].sum() == 1
        # 1 window of 10 feature nodes + enhancement nodes: primal when L <= N
        L, n = (10 + x, 256) if kind == "bcn-nodes" else (510, x)
        assert g.loc[g["auto"], "form"].item() == ("primal" if L <= n else "dual")
    assert f[f["kind"] == "mlp-width"]["x"].tolist() == [32]


def test_step_costs_add_the_env_to_every_update_and_compare_with_table_ii():
    costs = bench.step_costs(tasks=("INP",), reps=3, warmup=1, env_steps=50, profile_reps=2,
                             batch_size=32)
    assert list(costs["variant"]) == list(bench.STEP_VARIANTS)
    assert (costs[["obs_dim", "act_dim"]].values == [4, 1]).all()  # InvertedPendulum-v5
    assert costs["critic"].tolist() == ["mlp", "v2", "v2", "v2"]  # the construction timed
    assert bench.constructions(costs) == "v2"
    assert bench.constructions(costs.drop(columns="critic")) == "v1"  # a file from before
    np.testing.assert_allclose(costs["step_ms"], costs["env_ms"] + costs["update_ms"])
    np.testing.assert_allclose(costs["update_ms"],
                               costs[["critic_ms", "actor_ms", "target_ms"]].sum(axis=1))
    assert ((costs["arith_frac"] > 0) & (costs["arith_frac"] < 1)).all()
    assert ((costs["headroom"] > 0) & (costs["headroom"] < 1)).all()
    r = bench.step_ratios(costs)
    assert len(r) == len(bench.STEP_VARIANTS) - 1  # every broad-critic variant against DDPG
    assert (r["paper ratio"] == 429.12 / 1324.22).all()  # Table II, INP
    np.testing.assert_allclose(r["ratio"], r["step_ms"] / r["DDPG step_ms"])
    assert (r["meets paper"] == (r["ratio"] <= r["paper ratio"])).all()


def test_sb3_comparison_runs_both_implementations_on_matched_settings():
    pytest.importorskip("stable_baselines3")
    from bcda import sb3bench

    f = sb3bench.compare(tasks=("INP",), algos=("td3",), steps=400, fast=True,
                         overrides=["learning_starts=300", "batch_size=32", "eval_episodes=2"])
    assert sorted(f["impl"]) == ["bcda", "bcda-fast", "sb3"]
    assert (f["steps_per_s"] > 0).all() and np.isfinite(f["final_return"]).all()
    s = sb3bench.summary(f)
    assert s["target"].item() == 2.0
    assert s["speed-up"].item() == s["bcda steps/s"].item() / s["sb3 steps/s"].item()
    assert s["fast speed-up"].item() == s["fast steps/s"].item() / s["sb3 steps/s"].item()
    assert "fast steps/s" not in sb3bench.summary(f[f["impl"] != "bcda-fast"])


def test_speed_options_time_every_fast_path_against_float32():
    f = bench.speed_options("INP", algos=("ddpg",), batch_size=32, reps=3, warmup=1)
    assert list(f["option"]) == list(bench.SPEED_OPTIONS)
    assert (f["ms"] > 0).all()
    assert f.loc[f["option"] == "float32", "speedup"].item() == 1.0
    np.testing.assert_allclose(f["speedup"], f["ms"].iloc[0] / f["ms"])


def test_keeping_freed_memory_removes_the_broad_critics_page_faults():
    """The A/B runs both settings in fresh processes; with glibc's default malloc a
    BCDA-DDPG update page-faults hundreds of times (its 1-3 MB float64 blocks are mmapped
    and trimmed anew), with freed memory kept almost never. 40 updates, not fewer: one
    late first touch of a 2-3 MB block (~600 faults) once made 8 kept updates average 82
    faults against the default's 1,608 (under the other xdist worker's load)."""
    f = bench.allocator_ab(tasks=("INP",), rounds=1, reps=40, warmup=10)
    assert len(f) == 4 and set(f["allocator"]) == {"default", "keep freed"}
    bcn = f[f["variant"] == "BCDA-DDPG (default)"].set_index("allocator")
    assert bcn.loc["default", "faults"] > 100
    assert bcn.loc["keep freed", "faults"] < bcn.loc["default", "faults"] / 20
    s = bench.allocator_summary(f)
    np.testing.assert_allclose(s["speed-up"], s["default ms"] / s["kept ms"])


def test_bench_cli_writes_the_csv_of_the_mode_asked_for(tmp_path):
    import subprocess
    import sys

    import pandas as pd

    out = tmp_path / "o.csv"
    p = subprocess.run([sys.executable, "-m", "bcda", "bench", "--task", "INP", "--reps", "2",
                        "--batch-size", "32", "--options", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    assert p.stdout.strip().endswith(f"wrote {out}")
    f = pd.read_csv(out)
    assert len(f) == 3 * len(bench.SPEED_OPTIONS) and set(f["option"]) == set(bench.SPEED_OPTIONS)


def test_sb3_full_length_is_resumable_and_evaluates_on_schedule(tmp_path, monkeypatch):
    pytest.importorskip("stable_baselines3")
    from bcda import sb3bench

    out = tmp_path / "full.csv"
    kw = dict(tasks=("INP",), algos=("ddpg",), steps=400, eval_every=200,
              overrides=["learning_starts=300", "batch_size=32", "eval_episodes=2"])
    f = sb3bench.full_length(out, seeds=(0,), **kw)
    assert list(f["step"]) == [200, 400] and (f["cpu_s"] > 0).all()
    monkeypatch.setattr(sb3bench, "run_sb3_curve", lambda cfg: 1 / 0)  # nothing is rerun
    again = sb3bench.full_length(out, seeds=(0,), **kw)
    pd.testing.assert_frame_equal(again, pd.read_csv(out))
    assert len(again) == 2


def test_sb3_full_length_table_compares_final_and_late_returns():
    from bcda import sb3bench

    def curves(returns_by_seed):
        return pd.DataFrame([{"task": "INP", "algo": "ddpg", "seed": s, "steps": 100,
                              "step": step, "return": r}
                             for s, rs in returns_by_seed.items()
                             for step, r in zip((25, 50, 75, 100), rs)])

    ours = curves({0: [0, 0, 10, 20], 1: [0, 0, 30, 40]})  # late: 15 and 35
    sb3 = curves({0: [0, 0, 5, 15], 1: [0, 0, 25, 35], 2: [0, 0, 45, 55]})  # 10, 30, 50
    t = sb3bench.full_length_table(sb3, ours).iloc[0]
    assert (t["ours seeds"], t["sb3 seeds"]) == (2, 3)
    assert t["ours final"] == 30 and t["sb3 final"] == 35
    assert t["ours late"] == 25 and t["sb3 late"] == 30
    sd = np.sqrt((np.std([15, 35], ddof=1) ** 2 + np.std([10, 30, 50], ddof=1) ** 2) / 2)
    assert t["late diff / sd"] == pytest.approx(-5 / sd)
    assert t["within seed spread"]


def test_fused_options_time_the_fast_path_against_the_reference_pair():
    f = bench.fused_options(tasks=("INP",), batch_size=32, reps=3, warmup=1)
    assert list(f["option"]) == ["reference", "fused"] and (f["ms"] > 0).all()
    assert f.loc[f["option"] == "reference", "speedup"].item() == 1.0
    np.testing.assert_allclose(f["speedup"], f["ms"].iloc[0] / f["ms"])


def test_every_bench_mode_flag_has_a_runner_and_every_runner_a_flag():
    import argparse

    from bcda import cli

    args = argparse.Namespace(batch_size="256", reps="100")
    assert {f.replace("-", "_") for f in cli.BENCH_MODES} == set(cli._bench_modes(args))
