"""The benchmark: every phase timed, the scaling curves mark the BCN's own ridge form."""

import numpy as np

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
