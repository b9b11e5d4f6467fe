"""How runs are run: the plan of a sweep, its dry run, and a resumable local process pool.

Each run without a result is trained in a worker process, which checkpoints it on a
schedule and when the sweep is stopped (Ctrl-C or SIGTERM), so a rerun of the same command
resumes it; SIGUSR1 drains the sweep. ``--retime`` trains stored runs of other CPUs again on
this one, for Table II's times only (:class:`bcda.runs.Retime`).
"""

from __future__ import annotations

import fnmatch
import glob
import json
import os
import shutil
import signal
import sys
import threading
import time
import warnings
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any, Callable, Iterable

from tqdm.auto import tqdm

from . import checkpoint as ckpt
from .config import ConfigError
from .costs import cpu_factors, run_cpu, step_cost
from .envs import ABBR, TASKS, check_env
from .runs import (Retime, Run, checkpoint_path, load_spec, spec_names, write_result)
from .train import cpu_name, train_logged


def plan(names: Iterable[str], steps: int, seeds: int, critic: str | None = None,
         overrides: dict[str, Any] | None = None, tasks: list[str] | None = None,
         runs: list[str] | None = None) -> dict[str, list[Run]]:
    """Runs of each spec (optionally only one critic kind, some tasks, or the runs whose name
    matches one of the globs ``runs``, e.g. ``REA-ddpg-bcn-s1-d157*``), in spec order."""
    out = {}
    for name in names:
        out[name] = [r for r in load_spec(name).runs(steps, seeds, overrides)
                     if (critic is None or r.config.critic == critic)
                     and (tasks is None or ABBR.get(r.config.env_id) in tasks)
                     and (runs is None or any(fnmatch.fnmatchcase(r.name, g) for g in runs))]
    for g in runs or []:  # a glob that selects nothing is a typo, not an empty plan
        if not any(fnmatch.fnmatchcase(r.name, g) for rs in out.values() for r in rs):
            raise ConfigError(f"--runs: {g!r} matches no run of {', '.join(names)} (with the "
                              "other filters); run names are listed by --dry-run")
    return out


def _distinct(planned: dict[str, list[Run]]) -> list[Run]:
    """The planned runs, a run that two specs share once (under the first)."""
    seen: dict[str, Run] = {}
    for runs in planned.values():
        for r in runs:
            seen.setdefault(r.key, r)
    return list(seen.values())


def unique_todo(planned: dict[str, list[Run]], data: Path) -> tuple[list[Run], int]:
    """Distinct runs with no result yet, cheapest first; and the number of distinct runs."""
    seen = _distinct(planned)
    todo = [r for r in seen if not r.path(data).exists()]
    todo.sort(key=lambda r: (step_cost(r.config, data) * r.config.steps, r.name))
    return todo, len(seen)


def retime_todo(planned: dict[str, list[Run]], data: Path,
                cpu: str | None = None) -> tuple[list[Retime], int]:
    """The distinct stored runs to time again on ``cpu`` (default: this machine's CPU
    model), cheapest first: those that ended ok (a diverged run's time is not Table II's),
    on another CPU model, and not yet retimed on this one; and the number of distinct
    stored runs planned."""
    cpu = cpu or cpu_name()
    stored = [r for r in _distinct(planned) if r.path(data).exists()]
    todo = []
    for r in stored:
        try:
            d = json.loads(r.path(data).read_text())
        except (OSError, ValueError):
            continue  # a broken file is verify's to report; its time is no use
        t = Retime(r.spec, r.label, r.config, cpu)
        if d.get("status") == "ok" and run_cpu(d) != cpu and not t.path(data).exists():
            todo.append(t)
    todo.sort(key=lambda r: (step_cost(r.config, data) * r.config.steps, r.name))
    return todo, len(stored)



def check_data_dir(data: Path, need_mb: int = 50) -> None:
    """Fail before any run starts if ``data`` is not writable or nearly full."""
    try:
        (data / "runs").mkdir(parents=True, exist_ok=True)
        (data / "logs").mkdir(parents=True, exist_ok=True)
        probe = data / "runs" / ".write-test"
        probe.write_text("x")
        probe.unlink()
    except OSError as e:
        raise ConfigError(f"--data: cannot write to {str(data)!r} ({e.strerror})") from None
    free = shutil.disk_usage(data).free / 2**20
    if free < need_mb:
        raise ConfigError(f"--data: only {free:.0f} MB free on {str(data)!r}; need {need_mb} MB")


def dry_run_retime(planned: dict[str, list[Run]], data: Path) -> str:
    """The plan of ``reproduce --retime``: the stored runs to time again on this CPU."""
    todo, stored = retime_todo(planned, data)
    lines = [f"  [retime] {r.label:<45} {r.name}  "
             f"~{step_cost(r.config, data) * r.config.steps / 3600:.2f} CPU h" for r in todo]
    hours = sum(step_cost(r.config, data) * r.config.steps for r in todo) / 3600
    lines.append(f"to retime on this CPU ({cpu_name()}): {len(todo)} of {stored} stored runs, "
                 f"~{hours:.1f} CPU h")
    return "\n".join(lines)


def dry_run(planned: dict[str, list[Run]], data: Path) -> str:
    lines = []
    for name, runs in planned.items():
        have = sum(r.path(data).exists() for r in runs)
        hours = sum(step_cost(r.config, data) * r.config.steps for r in runs
                    if not r.path(data).exists()) / 3600
        lines.append(f"{name}: {len(runs)} runs, {have} in {data}, "
                     f"~{hours:.1f} CPU h for the rest")
        for r in runs:
            if r.path(data).exists():
                lines.append(f"  [done] {r.label:<45} {r.name}")
            else:  # with its estimated cost, so the plan says how long each missing run takes
                hours = step_cost(r.config, data) * r.config.steps / 3600
                paused = " (checkpointed)" if checkpoint_path(r.path(data)).exists() else ""
                lines.append(f"  [todo] {r.label:<45} {r.name}{paused}  ~{hours:.2f} CPU h")
    todo, total = unique_todo(planned, data)
    hours = sum(step_cost(r.config, data) * r.config.steps for r in todo) / 3600
    lines.append(f"distinct runs: {total}, ~{hours:.1f} CPU h left")
    for cpu, (factor, n) in sorted(cpu_factors(data).items()):
        lines.append(f"priced for this CPU ({cpu_name()}): runs of {cpu} x{factor:.2f} "
                     f"(measured on {n} config{'s' * (n != 1)} both ran)")
    lines.append(f"to run: {len(todo)} of {total}")
    return "\n".join(lines)


def run_one(config_dict: dict[str, Any], path: str, key: str, log: str,
            checkpoint_every: int = 10_000) -> dict[str, Any]:
    """Train one run in a worker process and store it; returns a short summary.

    The run resumes from its checkpoint if there is one, and saves one every
    ``checkpoint_every`` steps (0: never on a schedule). On SIGTERM (the runner stopping)
    it checkpoints at the end of its current step and the worker exits."""
    saved = checkpoint_path(Path(path))
    signal.signal(signal.SIGTERM, ckpt.request_stop)  # an idle worker keeps the default
    try:
        with open(log, "a" if saved.exists() else "w") as f:
            try:
                result = train_logged(config_dict, lambda line: (f.write(line), f.flush()), saved,
                                      checkpoint_every)
            except ckpt.CheckpointSaved as e:
                f.write(f"stopped: checkpoint of step {e.step} saved\n")
                f.flush()
                os._exit(143)  # the worker goes with its run: the runner is stopping
        write_result(Path(path), result, key)
        saved.unlink(missing_ok=True)
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        if ckpt.stop_requested():  # asked to stop after the run's last step: its result is stored
            os._exit(143)
    return {"path": path, "status": result.status, "cpu_s": result.timing["cpu_s"]}


class Terminated(KeyboardInterrupt):
    """SIGTERM to the runner: stopped like Ctrl-C (workers reaped, finished runs kept)."""


def _on_sigterm(signum, frame) -> None:
    raise Terminated()


DRAIN = signal.SIGUSR1  # "finish the runs in progress, start no more"


def execute(todo: list[Run], data: Path, workers: int, progress: bool = True,
            hours: float | None = None, checkpoint_every: int = 10_000) -> list[dict]:
    """Run ``todo`` on a local process pool; Ctrl-C (or SIGTERM) stops cleanly, keeping
    finished runs; SIGUSR1 drains the sweep: the runs in progress finish, no other starts.

    A run that raises is reported with status ``failed (...)``; the others go on. With
    ``hours``, a run starts only if its estimated CPU time (one thread, so about its wall
    time) ends within ``hours`` of the sweep's start; the others are reported as not started.
    A run saves a checkpoint every ``checkpoint_every`` steps (0: only on SIGTERM).
    """
    done: list[dict] = []
    if not todo:
        return done
    cost = {r.key: step_cost(r.config, data) * r.config.steps for r in todo}
    left = sum(cost.values())
    deadline = None if hours is None else time.monotonic() + hours * 3600
    queue, late = list(todo), []
    _remove_dead_checkpoint_writes(todo, data)
    bar = tqdm(total=len(todo), disable=not progress, desc="runs", unit="run")
    futures: dict[Future, Run] = {}
    sigint = signal.getsignal(signal.SIGINT) or signal.SIG_DFL  # None: set outside Python
    sigterm = signal.signal(signal.SIGTERM, _on_sigterm)
    drained: list[Run] = []

    def drain(signum, frame) -> None:
        nonlocal left
        if queue:  # in progress: started and not done (one may be in its submit still)
            running = len(todo) - len(queue) - len(late) - len(drained) - len(done)
            print(f"\ndraining: {running} runs in progress finish, "
                  f"{len(queue)} will not start", file=sys.stderr, flush=True)
        left -= sum(cost[r.key] for r in queue)
        bar.total -= len(queue)
        bar.refresh()
        drained.extend(queue)
        queue.clear()

    sigdrain = signal.getsignal(DRAIN) or signal.SIG_DFL
    signal.signal(DRAIN, drain)

    def start_next() -> Future | None:
        nonlocal left
        while queue:
            r = queue.pop(0)
            if deadline is not None and time.monotonic() + cost[r.key] > deadline:
                late.append(r)
                left -= cost[r.key]
                bar.total -= 1
                bar.refresh()
                continue
            log = Path(data) / "logs" / f"{r.name}.log"
            # A worker spawned here inherits SIGINT ignored and SIGUSR1 blocked (dispositions
            # and the signal mask survive fork and exec; _init_worker then ignores both), so a
            # Ctrl-C or a drain sent to the whole process group does not kill it while it
            # imports. SIGUSR1 is blocked, not ignored (an ignored signal is discarded), so a
            # drain that arrives meanwhile is handled, not lost. A Ctrl-C then is lost (press
            # it again): handled inside the submit, it could leave a worker the pool misses.
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            mask = signal.pthread_sigmask(signal.SIG_BLOCK, {DRAIN})
            try:
                fut = pool.submit(run_one, r.config.to_dict(), str(r.path(data)), r.key,
                                  str(log), checkpoint_every)
                futures[fut] = r
            finally:
                signal.pthread_sigmask(signal.SIG_SETMASK, mask)
                signal.signal(signal.SIGINT, sigint)
            return fut
        return None

    try:
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"),
                                   initializer=_init_worker)
        pending = {f for f in (start_next() for _ in range(workers)) if f is not None}
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                r = futures[fut]
                try:
                    summary = fut.result()
                except Exception as e:  # one broken run (or worker) must not sink the sweep
                    why = (str(e).splitlines() or [""])[0]
                    summary = {"path": str(r.path(data)), "cpu_s": 0.0,
                               "status": f"failed ({type(e).__name__}: {why})"}
                done.append(summary)
                left -= cost[r.key]
                bar.set_postfix_str(f"last {r.name} {summary['status']}, "
                                    f"ETA ~{left / workers / 3600:.1f} h", refresh=False)
                bar.update(1)
                nxt = start_next()
                if nxt is not None:
                    pending.add(nxt)
    except KeyboardInterrupt:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C must not cut this short
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        signal.signal(DRAIN, signal.SIG_IGN)
        bar.close()
        _stop(pool)
        for r in todo:  # temp files of writes cut short; whole results stay
            pattern = glob.escape(f".{r.path(data).name}.") + "*.tmp"
            for tmp in r.path(data).parent.glob(pattern):
                tmp.unlink(missing_ok=True)
        kept = [r.name for r in todo if r.path(data).exists()]
        paused = [r.name for r in todo
                  if not r.path(data).exists() and checkpoint_path(r.path(data)).exists()]
        print(f"\ninterrupted: {len(kept)} of {len(todo)} runs finished and kept in "
              f"{todo[0].path(data).parent}" + "".join(f"\n  {n}" for n in kept)
              + (f"\n{len(paused)} checkpointed in {Path(data) / 'checkpoints'}, to resume:"
                 + "".join(f"\n  {n}" for n in paused) if paused else "")
              + "\nrerun the same command to continue", file=sys.stderr)
        raise
    finally:
        signal.signal(signal.SIGINT, sigint)
        signal.signal(signal.SIGTERM, sigterm)
        signal.signal(DRAIN, sigdrain)
    bar.close()
    pool.shutdown()
    if drained:
        print(f"not started, drained by SIGUSR1: {len(drained)} runs"
              + "".join(f"\n  {r.name}" for r in drained)
              + "\nrerun the same command to continue", file=sys.stderr)
    if late:
        print(f"not started, estimated to end after --hours {hours:g}: {len(late)} runs, "
              f"~{sum(cost[r.key] for r in late) / 3600:.1f} CPU h"
              + "".join(f"\n  {r.name}  ~{cost[r.key] / 3600:.2f} CPU h" for r in late),
              file=sys.stderr)
    return done


def _remove_dead_checkpoint_writes(todo: list[Run], data: Path) -> None:
    """Temporary checkpoint files of ``todo`` left by a killed writer (its pid, in the name,
    is gone); a live writer's, e.g. another runner's on this data/, are left alone."""
    for r in todo:
        saved = checkpoint_path(r.path(data))
        for tmp in saved.parent.glob(glob.escape(f".{saved.name}.") + "*.tmp"):
            try:
                os.kill(int(tmp.name.rsplit(".", 2)[-2]), 0)
            except ProcessLookupError:
                tmp.unlink(missing_ok=True)
            except (ValueError, PermissionError):
                continue


def _init_worker() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(DRAIN, signal.SIG_IGN)  # a drain is the runner's business
    # tqdm's default lock is a multiprocessing semaphore; a worker stopped by Ctrl-C could not
    # release it, and the resource tracker would warn about it at exit
    tqdm.set_lock(threading.RLock())


def _stop(pool: ProcessPoolExecutor) -> None:
    """Stop every worker now (SIGTERM: its run checkpoints and it exits; SIGKILL after a
    minute) and reap it."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    for p in procs:
        p.terminate()
    for p in procs:
        p.join(60)
        if p.is_alive():
            p.kill()
            p.join()
    pool.shutdown(wait=True, cancel_futures=True)


def train_missing(runs: list[Run], data: Path, workers: int) -> list[dict]:
    """Train ``runs`` that have no result in ``data`` (a notebook's ``run_missing=True``),
    on a local pool of ``workers``, as ``reproduce`` would."""
    check_data_dir(Path(data))
    todo, total = unique_todo({"missing": list(runs)}, Path(data))
    print(f"training {len(todo)} of {total} missing runs with {workers} workers into {data}")
    return execute(todo, Path(data), workers, progress=True)


LEAST = {"workers": 1, "steps": 1, "seeds": 1, "checkpoint-every": 0}
"""The least value of each integer option of a sweep."""


@dataclass(frozen=True)
class SweepOptions:
    """What ``python -m bcda reproduce`` is asked to do, checked once, when built."""

    data: Path
    only: tuple[str, ...] | None = None
    """Spec names (default: the paper's, :func:`bcda.runs.spec_names`)."""
    workers: int = 1
    steps: int = 100_000
    seeds: int = 5
    backend: str = "local"
    """'local' (a process pool here) or 'ray' (the CLI passes Ray's executor)."""
    dry: bool = False
    critic: str | None = None
    progress: bool = True
    overrides: dict[str, Any] = field(default_factory=dict)
    address: str | None = None
    tasks: tuple[str, ...] | None = None
    runs: tuple[str, ...] | None = None
    """Globs of run names (as ``--dry-run`` prints them)."""
    hours: float | None = None
    checkpoint_every: int = 10_000
    retime: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "data", Path(self.data))
        for name, least in LEAST.items():
            v = getattr(self, name.replace("-", "_"))
            if isinstance(v, bool) or not isinstance(v, int) or v < least:
                raise ConfigError(f"--{name}: expected an integer >= {least}, got {v!r}")
        for n in self.only or ():
            load_spec(n)  # unknown names fail here, before anything runs
        for t in self.tasks or ():
            if t not in TASKS:
                raise ConfigError(f"--tasks: unknown task {t!r}; accepted: {', '.join(TASKS)}")
        if self.backend not in ("local", "ray"):
            raise ConfigError(f"--backend: expected local or ray, got {self.backend!r}")
        if self.critic not in (None, "mlp", "bcn"):
            raise ConfigError(f"--critic: expected mlp or bcn, got {self.critic!r}")
        h = self.hours
        if h is not None and (isinstance(h, bool) or not isinstance(h, (int, float))
                              or not 0 < h < float("inf")):
            raise ConfigError(f"--hours: expected a number of hours > 0, got {h!r}")
        c = self.checkpoint_every
        if self.backend == "ray":
            for flag, given in (("--hours", h is not None), ("--checkpoint-every", c != 10_000),
                                ("--retime", self.retime)):
                if given:
                    raise ConfigError(f"{flag}: only with --backend local (a Ray cluster "
                                      "schedules its own tasks, on its own machines, and "
                                      "keeps no checkpoints)")

    @property
    def names(self) -> list[str]:
        return list(self.only or spec_names())


Executor = Callable[..., list[dict]]
"""A remote executor, ``(todo, data, address, progress, workers) -> summaries``, as
:func:`bcda.ray_backend.execute_ray`."""


def reproduce(opts: SweepOptions, remote: Executor | None = None) -> int:
    """The runner (``python -m bcda reproduce``): train the planned runs that have no
    result yet, or with ``opts.retime``, time the stored runs of other CPU models again on
    this one (:class:`bcda.runs.Retime`). ``remote`` runs them for ``backend='ray'``."""
    planned = plan(opts.names, opts.steps, opts.seeds, opts.critic, opts.overrides,
                   list(opts.tasks) if opts.tasks else None,
                   list(opts.runs) if opts.runs else None)
    data = opts.data
    if opts.dry:
        print(dry_run_retime(planned, data) if opts.retime else dry_run(planned, data))
        return 0
    if opts.backend == "ray" and remote is None:
        raise ConfigError("--backend ray: no Ray executor given (python -m bcda passes one)")
    check_data_dir(data)
    for env_id in sorted({r.config.env_id for runs in planned.values() for r in runs}):
        with warnings.catch_warnings():  # e.g. a --set env_id=... typo fails here, once
            warnings.simplefilter("ignore")
            check_env(env_id)
    if opts.retime:
        todo, stored = retime_todo(planned, data)
        print(f"to retime on this CPU ({cpu_name()}): {len(todo)} of {stored} stored runs "
              f"({opts.workers} workers)")
    else:
        todo, total = unique_todo(planned, data)
        print(f"to run: {len(todo)} of {total} ({opts.workers} workers, backend {opts.backend})")
    if opts.backend == "ray":
        results = remote(todo, data, opts.address, opts.progress, opts.workers)
    else:
        results = execute(todo, data, opts.workers, opts.progress, opts.hours,
                          opts.checkpoint_every)
    bad = [r for r in results if r["status"] != "ok"]
    print(f"finished {len(results)} runs; {len(bad)} not ok: "
          + ", ".join(f"{Path(r['path']).name} {r['status']}" for r in bad))
    return 1 if any(r["status"].startswith("failed") for r in results) else 0
