"""``--backend ray``: the runs of a sweep as Ray tasks, one CPU and one thread each.

Each task trains one run and returns its result file's content and its log; the driver
writes both (atomically, as the local backend does). Results therefore land in the
driver's ``data/`` whether or not the cluster shares a filesystem, and a sweep that is
killed and rerun skips the runs already written. Ray is an optional dependency
(``pip install ray``); without it ``--backend ray`` fails with a clear message.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import ray
from tqdm.auto import tqdm

from .costs import step_cost
from .runs import Run, result_text
from .train import atomic_write, train_logged


def _train(config_dict: dict[str, Any], key: str) -> tuple[str, str, str, float]:
    """Train one run; return (result file text, log text, status, CPU seconds)."""
    log: list[str] = []
    result = train_logged(config_dict, log.append)
    return result_text(result, key), "".join(log), result.status, result.timing["cpu_s"]


def execute_ray(todo: list[Run], data: Path, address: str | None = None,
                progress: bool = True, workers: int | None = None) -> list[dict]:
    """Run ``todo`` on the Ray cluster at ``address`` (None: a local instance)."""

    if not todo:
        return []
    started = not ray.is_initialized()
    if started:
        kw: dict[str, Any] = {"address": address} if address else {"num_cpus": workers}
        ray.init(include_dashboard=False, log_to_driver=False, **kw)
    task = ray.remote(num_cpus=1, max_retries=0)(_train)
    refs = {task.remote(r.config.to_dict(), r.key): r for r in todo}
    left = sum(step_cost(r.config, data) * r.config.steps for r in todo)
    cpus = max(float(ray.cluster_resources().get("CPU", 1)), 1.0)
    done: list[dict] = []
    bar = tqdm(total=len(todo), disable=not progress, desc="runs (ray)", unit="run")
    try:
        pending = list(refs)
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            r = refs[ready[0]]
            path = r.path(data)
            try:
                text, log, status, cpu_s = ray.get(ready[0])
                atomic_write(path, text)
                (Path(data) / "logs" / f"{r.name}.log").write_text(log)
            except Exception as e:  # one failed task must not sink the sweep
                why = (str(e).splitlines() or [""])[0]
                status, cpu_s = f"failed ({type(e).__name__}: {why})", 0.0
            done.append({"path": str(path), "status": status, "cpu_s": cpu_s})
            left -= step_cost(r.config, data) * r.config.steps
            bar.set_postfix_str(f"last {r.name} {status}, ETA ~{left / cpus / 3600:.1f} h",
                                refresh=False)
            bar.update(1)
    finally:
        bar.close()
        if started:
            ray.shutdown()
    return done
