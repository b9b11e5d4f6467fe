"""Probe (issue 36): why the v3 broad critic, the closer fit, is not the default.

1. Synthetic regression (6 inputs, sin targets), 100 accumulated fits of 256 samples: the
   output-weight norm, and how far Q moves between one and two threads and the fused path
   (rounding only), for v2 and v3.
2. On each task's random-policy sample (bcda.capability), v3 with its linear feature block
   replaced by the standardised input (the same span, no repeats): capability scores and the
   condition number of A^T A.

    python scripts/v3_conditioning.py INP REA HCH PUS     (about 2 CPU minutes)

Writes data/diagnostics/v3_conditioning.json (the method page's numbers, through
critic_capability).
"""

import json
import sys
from pathlib import Path

import torch

from bcda.bcn import BCN, ridge
from bcda.capability import V2, V3, HELD_OUT, TRAIN, TARGETS, bounds, passes, random_policy_sample, score
from bcda.config import BCNConfig
from bcda.train import provenance

F64 = torch.float64


def rounding(cfg: BCNConfig) -> dict[str, float]:
    """Output-weight norm, max |Q|, and how far Q moves with two threads and the fused path."""
    g = torch.Generator().manual_seed(0)
    x = torch.randn(4096, 6, generator=g, dtype=F64)
    y = torch.sin(x).sum(1) + 0.1 * torch.randn(4096, generator=g, dtype=F64)
    q, norm = {}, 0.0
    for name, fused, threads in (("one", False, 1), ("two", False, 2), ("fused", True, 1)):
        torch.set_num_threads(threads)
        net = BCN(6, BCNConfig(**{**cfg.__dict__, "fused": fused}), torch.Generator().manual_seed(3))
        gi = torch.Generator().manual_seed(5)
        for _ in range(100):
            idx = torch.randint(0, 4096, (256,), generator=gi)
            net.fit(x[idx], y[idx])
        q[name], norm = net(x).detach(), net.weight.norm().item()
    torch.set_num_threads(1)
    return {"w_norm": norm, "max_abs_q": q["one"].abs().max().item(),
            **{f"moved_{k}": (q[k] - q["one"]).abs().max().item() for k in ("two", "fused")}}


def deduplicated(cfg: BCNConfig):
    """A = [1 | standardised x | H]: v3's span without its repeated linear columns."""
    def fit(train, y):
        net = BCN(train.x.shape[1], cfg, torch.Generator().manual_seed(0), act_dim=train.act.shape[1])
        net.features.calibrate(train.x)
        f, mask = net.features, net.features.enhancement_mask

        def design(x):
            xs = (x.to(F64) - f.mean.to(F64)) / f.std.to(F64)
            return torch.cat([torch.ones(len(x), 1, dtype=F64), xs, f(x).to(F64)[:, mask]], 1)
        A = design(train.x)
        W, _ = ridge(A, y, cfg.lam)
        fit.cond = torch.linalg.cond(A.T @ A).item()
        return lambda x: (design(x) @ W).squeeze(1)
    return fit


def main(tasks: list[str], out: Path = Path("data/diagnostics/v3_conditioning.json")) -> None:
    result = {"rounding": {}, "deduplicated": [], "provenance": provenance()}
    for label, cfg in (("v2", V2), ("v3", V3)):
        result["rounding"][label] = got = rounding(cfg)
        print(label, {k: float(f"{v:.3g}") for k, v in got.items()}, flush=True)
    for task in tasks:
        train, test = random_policy_sample(task, TRAIN + HELD_OUT).split(TRAIN)
        reg = deduplicated(V3)
        for name in TARGETS:
            got = score(reg, train, test, name)
            ok = passes(got, bounds(task, name))
            result["deduplicated"].append({"task": task, "target": name, **got, "passes": bool(ok),
                                           "cond_AtA": reg.cond})
            print(task, name, {k: round(v, 4) for k, v in got.items()},
                  "passes" if ok else "misses", f"cond(A^T A) {reg.cond:.2g}", flush=True)
    out.write_text(json.dumps(result, indent=1))
    print("wrote", out)


if __name__ == "__main__":
    torch.set_num_threads(1)
    main(sys.argv[1:] or ["INP", "REA", "HCH", "PUS"])
