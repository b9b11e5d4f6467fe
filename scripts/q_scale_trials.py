"""The Q-scale probe trials of the diagnostics page (data/diagnostics/inp_q_scale.json).

Each trial is a BCDA-DDPG run on InvertedPendulum-v5 with ``bcda.diagnostics.report``
called every ``--every`` steps on 1024 held-out replay samples drawn with the report's own
RNG (the torch RNG is saved and restored around it), so the run's returns are bitwise
those of the same run without the probe.

    python scripts/q_scale_trials.py run QUEUE OUT.jsonl    # one trial per queue line
    python scripts/q_scale_trials.py collect OUT.jsonl ... data/diagnostics/inp_q_scale.json

A queue line is ``seed|steps|override,override|label``, e.g. ``0|30000|bcn.dropout=0.2|dropout0.2``.
The committed file's trials: first (code afdfed5, one BCN per critic, actor lr 3e-4) one
BCN (30k, its probes to 37.5k), lam 1000, MLP, lam 100, dropout 0.2 (seeds 0 and 1),
n_critics=2; then (code bde819e) the pair of BCNs (``bcn.ensemble=2``: torch's median of
two, the lower, i.e. the minimum; now ``bcn.ensemble_q=min``) on seeds 0-3, and the pair
with ``actor_lr=1e-4`` on seeds 0-2 (now the default). About 10-15 CPU minutes each.
"""

import json
import subprocess
import sys
import time

import numpy as np
import torch

import bcda
from bcda.config import DDPGConfig, with_overrides
from bcda.diagnostics import report


def run(queue: str, out: str, every: int = 2500) -> None:
    torch.set_num_threads(1)
    for line in open(queue):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        seed, steps, ov, label = line.split("|")
        ov = [o for o in ov.split(",") if o]
        cfg = with_overrides(DDPGConfig(env_id="InvertedPendulum-v5", critic="bcn",
                                        seed=int(seed), progress=False),
                             [*ov, f"steps={steps}"])  # overrides apply to today's defaults
        t, probes = time.time(), []

        def probe(p) -> bool:
            if p.step % every == 0:
                state = torch.get_rng_state()
                r = report(p.agent.critic, p.buffer, p.agent.actor, cfg.gamma, n=1024,
                           seed=p.step)
                torch.set_rng_state(state)
                r.update(step=p.step, ret=p.mean_return)
                probes.append({k: round(v, 4) if isinstance(v, float) else v
                               for k, v in r.items()})
                print(label, probes[-1], flush=True)
            return False

        r = bcda.train(cfg, stop=probe)
        ph = r.timing["phases"]
        rets = np.array(r.returns)
        rec = {"label": f"{label} s{seed}", "ov": ov, "seed": int(seed), "status": r.status,
               "max": float(rets.max()),
               "first900": next((s for s, x in zip(r.steps, rets) if x >= 900), None),
               "final": float(rets[-10:].mean()),
               "critic_ms": 1000 * ph["critic"]["cpu_s"] / max(ph["critic"]["calls"], 1),
               "actor_ms": 1000 * ph["actor"]["cpu_s"] / max(ph["actor"]["calls"], 1),
               "returns": [round(x, 1) for x in rets], "probes": probes,
               "wall": round(time.time() - t)}
        with open(out, "a") as f:
            f.write(json.dumps(rec) + "\n")


def collect(inputs: list[str], out: str) -> None:
    """Trials of ``run`` outputs (.jsonl, run at the current commit) and of earlier collected
    files (.json, each trial keeping its own code version), in order, into ``out``."""
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    head = {"what": "BCDA-DDPG on InvertedPendulum-v5: every 2500 steps, "
                    "bcda.diagnostics.report on 1024 held-out replay samples (its own RNG; the "
                    "probe leaves the run's returns bitwise unchanged). q_mean is Q(s, a) at "
                    "replay pairs; with reward 1 per step and gamma 0.99 no true Q exceeds 100.",
            "runner": "scripts/q_scale_trials.py"}
    recs = []
    for f in inputs:
        if f.endswith(".json"):  # an earlier collected file: its description and trials
            old = json.load(open(f))
            head = {k: old[k] for k in head if k in old}
            recs += [{"code": old.get("code"), **r} for r in old["trials"]]
        else:
            recs += [{"code": commit, **json.loads(line)} for line in open(f) if line.strip()]
    json.dump({**head, "trials": recs}, open(out, "w"), indent=0)  # code: per trial


if __name__ == "__main__":
    if sys.argv[1:2] == ["run"] and len(sys.argv) == 4:
        run(sys.argv[2], sys.argv[3])
    elif sys.argv[1:2] == ["collect"] and len(sys.argv) >= 4:
        collect(sys.argv[2:-1], sys.argv[-1])
    else:
        sys.exit(__doc__)
