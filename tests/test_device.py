"""The device option (issue 41): the CPU results and keys are those of the stored runs, a
CUDA device that is not here is refused in one line, and the GPU path runs where a GPU is."""

import glob
import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch

import bcda
from bcda import bench
from bcda import runs
from bcda.config import DDPGConfig, config_from_dict, with_overrides
from bcda.train import cpu_name

DATA = Path(__file__).resolve().parent.parent / "data"
CUDA = torch.cuda.is_available()


def _stored() -> list[tuple[Path, dict]]:
    return [(Path(f), json.loads(Path(f).read_text()))
            for f in sorted(glob.glob(str(DATA / "runs" / "*.json")))]


def test_every_stored_run_keeps_its_key():
    """Each file's config, read with today's code, hashes to the key in its name and body."""
    files = _stored()
    assert len(files) >= 150
    for path, d in files:
        key = runs.config_key(config_from_dict(d["config"]))
        assert key == d["key"] and path.stem.endswith(key), path.name


def test_the_device_stays_out_of_a_cpu_run_key_and_enters_a_cuda_one():
    cfg = DDPGConfig(critic="bcn")
    assert runs.config_key(cfg) == runs.config_key(with_overrides(cfg, ["device=cpu"]))
    assert runs.config_key(cfg) != runs.config_key(with_overrides(cfg, ["device=cuda"]))


@pytest.mark.slow
def test_a_stored_run_of_this_cpu_model_is_reproduced_bitwise_through_its_first_updates():
    """Today's code trains a stored run's config to the same returns, bit for bit, over its
    first 12 evaluations (1,000 updates past the warm-up), on a run stored on this CPU model
    (another model rounds otherwise). The cheapest such run is taken."""
    mine = [(p, d) for p, d in _stored() if d["provenance"]["machine"]["cpu"] == cpu_name()]
    if not mine:
        pytest.skip(f"no stored run on this CPU model ({cpu_name()})")
    order = ["INP", "REA", "DIN", "PUS", "HCH", "ANT", "HUM"]
    path, d = min(mine, key=lambda pd: (order.index(pd[0].name[:3]), pd[0].name))
    cfg = config_from_dict({**d["config"], "progress": False})
    n = 12
    result = bcda.train(cfg, stop=lambda p: p.step >= d["steps"][n - 1])
    assert result.returns[:n] == d["returns"][:n], path.name


@pytest.mark.skipif(CUDA, reason="CUDA is available here")
@pytest.mark.parametrize("argv", [
    ["train", "--env", "INP", "--critic", "bcn", "--steps", "300", "--out", "/tmp/never",
     "--device", "cuda"],
    ["reproduce", "--only", "fig6", "--dry-run", "--device", "cuda"],
    ["bench", "--device", "cuda", "--device-steps", "/tmp/never.csv"],
])
def test_cuda_without_a_gpu_exits_2_with_one_line(argv):
    p = subprocess.run([sys.executable, "-m", "bcda", *argv], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 2 and p.stdout == ""
    assert p.stderr.strip().splitlines() == [
        f"error: device: 'cuda' asked for, but this torch ({torch.__version__}) sees no CUDA "
        "GPU; use --device cpu"]


def test_the_device_benchmark_runs_on_the_cpu_and_prices_each_bcda_against_its_algorithm():
    variants = {k: bench.GPU_VARIANTS[k] for k in ("DDPG", "BCDA-DDPG", "SAC", "BCDA-SAC")}
    f = bench.device_steps("cpu", tasks=("INP",), reps=2, warmup=1, variants=variants)
    assert list(f["variant"]) == list(variants) and (f["update_ms"] > 0).all()
    assert f["device_name"].iloc[0] == cpu_name()
    row = f.set_index("variant")
    assert row.loc["BCDA-DDPG", "ratio"] == pytest.approx(
        row.loc["BCDA-DDPG", "update_ms"] / row.loc["DDPG", "update_ms"])
    assert row.loc["BCDA-DDPG", "paper_ratio"] == pytest.approx(429.12 / 1324.22)
    assert row["ratio"].isna().tolist() == [True, False, True, False]


@pytest.mark.skipif(not CUDA, reason="no CUDA GPU here")
@pytest.mark.parametrize("algo", ["ddpg", "sac"])
def test_a_short_run_trains_on_the_gpu(algo):
    cfg = bcda.config.CONFIGS[algo](critic="bcn", steps=600, learning_starts=300, batch_size=64,
                                    eval_every=300, eval_episodes=1, progress=False,
                                    device="cuda")
    result = bcda.train(cfg)
    assert result.status == "ok" and len(result.returns) == 2


def test_every_archived_spec_plans_stored_runs_of_its_critic_only():
    """An archived spec (``specs/archive/``) is a set of stored results: each of its runs is
    in data/runs/, and its broad critic is the construction it names, never today's."""
    names = runs.archive_names()
    assert {f"fig{i}_v1" for i in range(3, 9)} <= set(names)
    for name in names:
        spec = runs.load_spec(name)
        planned = spec.runs(100_000, 5)
        missing = [r.name for r in planned if not r.path(DATA).exists()]
        assert missing == [], (name, missing[:3])
        assert {r.config.bcn.features for r in planned if r.config.critic == "bcn"} \
            == {spec.bcn_features}
    assert "fig3_v1" not in runs.spec_names()  # not run by a plain `reproduce`
