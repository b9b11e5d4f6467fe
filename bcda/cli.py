"""Command line: ``python -m bcda train ...``. Bad input gets one line and exit code 2."""

from __future__ import annotations

import argparse
import dataclasses
import json
import re
import sys
import warnings
from pathlib import Path

from tqdm.auto import tqdm

from . import bench
from .bench import bench_updates, ratios
from .config import (CONFIGS, CRITICS, ConfigError, DDPGConfig, _split, config_class,
                     config_from_dict, with_overrides)
from .diagnostics import study
from .envs import TASKS, check_env
from .replay import replay
from .results import DATA, ResultsError, compare_runs, provenance_diff, read_result, read_run
from .runner import LEAST, SweepOptions, reproduce
from .runs import RETIMES
from .sb3bench import compare, full_length, full_length_table, stored_curves, summary
from .train import atomic_write, provenance, train
from .utils import torch_device

EPILOG = """\
examples:
  python -m bcda train --env InvertedPendulum-v5 --algo ddpg --critic bcn --steps 20000 \\
      --seed 0 --out runs/inp-bcn --set bcn.lam=2**-20
  python -m bcda train --env HalfCheetah-v5 --algo td3 --critic mlp --out runs/hch-td3
  python -m bcda rerun runs/hch-td3/run.json   # train it again, compare bitwise

--set takes any config field (see bcda.config), BCN fields as bcn.NAME;
lam-like values accept a number or a power of two written 2**-N.
"""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2, no usage dump
        self.exit(2, f"error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="python -m bcda", description=__doc__.splitlines()[0],
                formatter_class=argparse.RawDescriptionHelpFormatter, epilog=EPILOG)
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    t = sub.add_parser("train", help="train one agent and write curve.csv and run.json",
                       formatter_class=argparse.RawDescriptionHelpFormatter, epilog=EPILOG)
    t.add_argument("--env", default="InvertedPendulum-v5",
                   help="Gymnasium id or paper abbreviation (INP, DIN, REA, PUS, ANT, HCH, HUM)")
    t.add_argument("--algo", default="ddpg", help=f"one of {', '.join(CONFIGS)}")
    t.add_argument("--critic", default="mlp", help=f"one of {', '.join(CRITICS)}")
    t.add_argument("--steps", default="100000", help="environment steps (paper: 100000)")
    t.add_argument("--seed", default="0", help="integer seed >= 0")
    t.add_argument("--out", required=True, type=Path, help="output directory")
    t.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config field, e.g. batch_size=64 or bcn.lam=2**-20")
    t.add_argument("--no-progress", action="store_true", help="no progress bar")
    t.add_argument("--device", default="cpu", help="cpu (default), cuda or cuda:N")

    rr = sub.add_parser("rerun", help="train a stored result again and compare it bitwise")
    rr.add_argument("file", type=Path,
                    help="a data/runs/*.json result, or a run.json (or its directory) from train")
    rr.add_argument("--no-progress", action="store_true", help="no progress bar")

    r = sub.add_parser("reproduce", help="run the paper's experiments (resumable) into data/",
                       epilog="Ctrl-C or SIGTERM stops the sweep (runs in progress checkpoint); "
                              "SIGUSR1 drains it (runs in progress finish, no other starts).")
    r.add_argument("--only", default="", help="comma-separated specs, e.g. fig3,fig6 (default all)")
    r.add_argument("--workers", default="2", help="parallel runs, one thread each")
    r.add_argument("--steps", default="100000", help="steps per run (paper: 100000)")
    r.add_argument("--seeds", default="5", help="seeds per cell (paper: 5)")
    r.add_argument("--data", default=None, type=Path, help="results directory (default: data/)")
    r.add_argument("--backend", default="local", choices=("local", "ray"),
                   help="local process pool, or an existing Ray cluster (--address)")
    r.add_argument("--address", default=None,
                   help="--backend ray: the cluster's address, e.g. ray://head:10001 or auto "
                        "(default: start a local Ray instance with --workers CPUs)")
    r.add_argument("--critic", default=None, choices=CRITICS, help="only runs with this critic")
    r.add_argument("--tasks", default="", help="only these tasks, e.g. INP,REA (default all)")
    r.add_argument("--runs", default="", metavar="GLOBS",
                   help="only runs whose name matches one of these comma-separated globs, "
                        "e.g. 'REA-ddpg-bcn-s1-d157*' (names as --dry-run prints them)")
    r.add_argument("--hours", default=None, metavar="H",
                   help="start a run only if it is estimated to end within H hours of now; "
                        "report the others (e.g. the time left in a session)")
    r.add_argument("--checkpoint-every", default="10000", metavar="STEPS",
                   help="a run in progress saves its whole state to data/checkpoints/ every "
                        "STEPS steps (default 10000; 0: only when the sweep is stopped). A "
                        "Humanoid checkpoint holds its replay buffer, ~300 MB")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a field in every run (changes the run keys)")
    r.add_argument("--retime", action="store_true",
                   help="train the selected stored runs of other CPU models again on this one, "
                        "for Table II's times only (into data/retimes/)")
    r.add_argument("--dry-run", action="store_true", help="print the plan and exit")
    r.add_argument("--device", default="cpu",
                   help="cpu (default), cuda or cuda:N for every run (part of a run's key)")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")

    v = sub.add_parser("verify", help="check every stored result file (schema, checksum)")
    v.add_argument("--data", default=None, type=Path, help="results directory (default: data/)")
    v.add_argument("--replay", default=None, metavar="STEPS",
                   help="also train the stored runs of --runs again up to their evaluation at "
                        "STEPS and compare every evaluation return, bit for bit")
    v.add_argument("--runs", default="*-s0-*", metavar="GLOB",
                   help="--replay: result files to replay, a glob under data/runs/ (*-s0-*)")
    v.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="--replay: override the stored config, e.g. bcn.fused=true")

    d = sub.add_parser("diagnose", help="the broad-critic diagnostics study (book page)")
    d.add_argument("--task", default="INP", type=str.upper, choices=list(TASKS),
                   help="the task whose MLP-DDPG snapshot is evaluated (INP)")
    d.add_argument("--out", type=Path, default=None,
                   help="JSON file (default: data/diagnostics/<task>_policy_evaluation.json)")
    d.add_argument("--updates", default="12000", help="policy-evaluation updates per critic")
    d.add_argument("--snapshot-step", default="20000", help="MLP-DDPG steps before the snapshot")
    d.add_argument("--no-progress", action="store_true", help="no progress bar")
    d.add_argument("--ablation", action="store_true",
                   help="also fit the literal rule with one property changed at a time")
    d.add_argument("--v1", action="store_true",
                   help="also fit the default rule on the v1 construction (no biases)")
    d.add_argument("--variant", action="append", default=[], metavar="NAME:KEY=VALUE,...",
                   help="also fit the default BCN with these overrides, e.g. "
                        "'no action windows:bcn.action_windows=0' (repeatable)")

    b = sub.add_parser("bench", help="per-update thread CPU cost, MLP vs BCN, interleaved")
    b.add_argument("--task", default="HCH", choices=("INP", "HCH", "HUM"),
                   help="observation/action sizes to use")
    b.add_argument("--batch-size", default="256", help="minibatch size")
    b.add_argument("--reps", default="100", help="timed updates per variant")
    b.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="config override for every variant, e.g. bcn.fit=accumulate")
    b.add_argument("--out", type=Path, default=None, metavar="CSV",
                   help="also write the per-phase table to this CSV (the book reads data/bench/)")
    b.add_argument("--device", default="cpu",
                   help="--device-steps: cpu (default), cuda or cuda:N")
    for flag, text in BENCH_MODES.items():
        b.add_argument(f"--{flag}", type=Path, default=None, metavar="CSV",
                       help=f"instead: {text}")
    b.add_argument("--sb3-steps", default=None,
                   help="--sb3, --sb3-full: environment steps per run (20000, 100000)")
    b.add_argument("--sb3-seeds", default=None, help="--sb3, --sb3-full: seeds 0..N-1 (1, 3)")
    b.add_argument("--sb3-fast", action="store_true",
                   help="--sb3: also time ours with the opt-in fast paths (bfloat16, fused Adam)")
    b.add_argument("--sb3-tasks", default="INP,HCH", help="--sb3-full: tasks")
    b.add_argument("--sb3-algos", default="ddpg", help="--sb3-full: algorithms")
    return p


BENCH_MODES = {  # bench --FLAG CSV: what each mode writes instead (see _bench_modes)
    "device-steps": ("wall ms of one update of DDPG, BCDA-DDPG (default and paper-literal), TD3 "
                     "and SAC with either critic on every task's sizes, on --device (CUDA-"
                     "synchronised), interleaved, into this CSV (scripts/gpu_bench.sh)"),
    "scaling": ('the scaling curves (BCN fit vs nodes and batch, primal and dual; MLP step vs '
                'width) into this CSV'),
    "steps": ('the cost of one DDPG training step (env + update) on each of the 7 tasks, MLP vs'
              ' BCN default vs paper-literal, into this CSV; prints the BCDA/DDPG ratios '
              "against the paper's Table II"),
    "sb3": ('ours against Stable-Baselines3 (DDPG, TD3, SAC on HCH and INP, matched settings,'
            ' one thread): steps/s and final return'),
    "options": ('the opt-in fast paths (fused Adam, bfloat16) against float32, MLP-critic '
                "DDPG/TD3/SAC updates at --task's sizes, into this CSV"),
    "fused": ('BCDA-DDPG updates on the reference path and on the bcn.fused fast path (the '
              'default), interleaved, on INP, HCH and HUM, into this CSV'),
    "allocator": ("DDPG and BCDA-DDPG updates with glibc's default malloc and with freed memory "
                  'kept (utils.keep_freed_memory), in alternating fresh processes, on INP, HCH and '
                  'HUM, into this CSV'),
    "sb3-full": ("SB3's learning curves at the protocol's length (resumable: cells in CSV are "
                 'kept), to compare returns with our stored runs'),
}


def _device(name: str) -> str:
    """``--device``, checked here: a CUDA device on a machine without one exits 2 at once."""

    name = name.strip().lower()
    if re.fullmatch(r"cpu|cuda(:\d+)?", name) is None:
        raise ConfigError(f"--device: expected cpu, cuda or cuda:N, got {name!r}")
    torch_device(name)
    return name


def _posint(name: str, text: str, least: int = 1) -> int:
    t = text.strip().replace("_", "")
    if not re.fullmatch(r"[0-9]+", t) or int(t) < least:
        raise ConfigError(f"--{name}: expected an integer >= {least}, got {text!r}")
    return int(t)


def cmd_reproduce(args: argparse.Namespace) -> int:
    def items(text: str) -> tuple[str, ...] | None:
        return tuple(t.strip() for t in text.split(",") if t.strip()) or None

    opts = SweepOptions(
        data=args.data or Path(__file__).resolve().parent.parent / "data",
        only=items(args.only), workers=_int("workers", args.workers),
        steps=_int("steps", args.steps), seeds=_int("seeds", args.seeds),
        backend=args.backend, dry=args.dry_run, critic=args.critic,
        progress=not args.no_progress, overrides=_device_set(args), address=args.address,
        tasks=tuple(t.upper() for t in items(args.tasks) or ()) or None, runs=items(args.runs),
        hours=_hours(args.hours), checkpoint_every=_int("checkpoint-every", args.checkpoint_every),
        retime=args.retime)
    remote = None
    if opts.backend == "ray" and not opts.dry:
        try:  # Ray is optional and heavy: imported only for --backend ray
            from .ray_backend import execute_ray as remote
        except ImportError as e:
            raise ConfigError(f"--backend ray: not available ({e})") from None
    return reproduce(opts, remote)


def _int(name: str, text: str) -> int:
    """An integer option as typed (``10_000`` too); its range is the runner's to check."""

    t = text.strip().replace("_", "")
    if not re.fullmatch(r"-?[0-9]+", t):
        raise ConfigError(f"--{name}: expected an integer >= {LEAST[name]}, got {text!r}")
    return int(t)


def _device_set(args: argparse.Namespace) -> dict[str, str]:
    """``--set`` overrides, with ``device`` from ``--device`` (cpu adds nothing: the stored
    runs' keys)."""
    overrides = dict(_split(o) for o in args.set)
    device = _device(args.device)
    if device != "cpu":
        overrides["device"] = device
    return overrides


def _hours(text: str | None) -> float | None:
    if text is None:
        return None
    try:
        return float(text)
    except ValueError:
        raise ConfigError(f"--hours: expected a number of hours > 0, got {text!r}") from None


def cmd_verify(args: argparse.Namespace) -> int:
    data = args.data or DATA
    files = sorted((data / "runs").glob("*.json"))
    retimes = sorted((data / RETIMES).glob("*.json"))  # NAME@CPU.json: reproduce --retime
    bad = []
    for f in files + retimes:
        try:
            d = read_run(f)
            if not f.name.split("@")[0].removesuffix(".json").endswith(f"-{d['key']}"):
                raise ResultsError(f"{f}: file name does not end with its key {d['key']}")
        except ResultsError as e:
            bad.append(str(e))
    for b in bad:
        print(f"error: {b}", file=sys.stderr)
    print(f"{len(files) + len(retimes) - len(bad)} of {len(files) + len(retimes)} result files "
          f"in {data / 'runs'}" + (f" and {data / RETIMES}" if retimes else "") + " are intact")
    if bad or args.replay is None:
        return 1 if bad else 0
    return _replay(data, _posint("replay", args.replay), args.runs, args.set)


def _replay(data: Path, steps: int, pattern: str, overrides: list[str]) -> int:
    """verify --replay: every matching run trained again to ``steps``, one line each."""

    files = sorted((data / "runs").glob(pattern if pattern.endswith(".json") else pattern + ".json"))
    if not files:
        raise ConfigError(f"--runs: no result file matches {pattern!r} in {data / 'runs'}")
    differ = 0
    for f in tqdm(files, desc=f"replay to step {steps}", unit="run", disable=len(files) < 2):
        r = replay(f, steps, overrides)
        where = "" if r.same_machine else " (another CPU than the run's)"
        if r.compared == 0:
            line = f"no evaluation to compare  {r.file}: it stopped before step {steps}{where}"
        elif r.identical:
            line = f"identical  {r.file}: {r.compared} evaluations{where}"
        else:
            differ += 1
            line = (f"DIFFERENT  {r.file}: from step {r.first_difference} of {r.compared} "
                    f"evaluations, by up to {r.max_abs_difference:.4g}{where}")
        tqdm.write(line)
    print(f"{len(files) - differ} of {len(files)} replayed runs identical up to step {steps}")
    return 1 if differ else 0


def cmd_diagnose(args: argparse.Namespace) -> int:
    out = args.out or (Path(__file__).resolve().parent.parent / "data" / "diagnostics"
                       / f"{args.task.lower()}_policy_evaluation.json")
    updates = _posint("updates", args.updates)
    _check_writable(out.parent)
    variants = {}
    for v in args.variant:
        name, sep, sets = v.partition(":")
        if not sep or not name.strip() or not sets.strip():
            raise ConfigError(f"--variant: expected NAME:KEY=VALUE[,KEY=VALUE], got {v!r}")
        variants[name.strip()] = [s.strip() for s in sets.split(",") if s.strip()]
    for sets in variants.values():  # a bad key fails here, before the MLP trains
        with_overrides(DDPGConfig(critic="bcn"), sets)
    result = study(TASKS[args.task], snapshot_step=_posint("snapshot-step", args.snapshot_step),
                   updates=updates, every=max(updates // 4, 1), progress=not args.no_progress,
                   ablation=args.ablation, v1=args.v1, variants=variants)
    result["provenance"] = provenance()
    atomic_write(out, json.dumps(result, indent=1))
    print(f"wrote {out}")
    return 0


def _bench_modes(args: argparse.Namespace) -> dict:
    """``bench --FLAG CSV`` modes: FLAG -> a function giving (the frame written to CSV, the
    tables printed). Checked in this order; the first flag given wins."""

    batch, reps = (lambda: _posint("batch-size", args.batch_size)), (
        lambda: _posint("reps", args.reps))

    def options():
        f = bench.speed_options(args.task, batch_size=batch(), reps=reps())
        return f, [f]

    def sb3():
        f = compare(seeds=range(_posint("sb3-seeds", args.sb3_seeds or "1")),
                    steps=_posint("sb3-steps", args.sb3_steps or "20000"), fast=args.sb3_fast)
        return f, [summary(f)]

    def sb3_full():
        algos = [a.strip().lower() for a in args.sb3_algos.split(",") if a.strip()]
        bad = [a for a in algos if a not in ("ddpg", "td3", "sac")]
        if bad or not algos:
            raise ConfigError(f"--sb3-algos: expected ddpg, td3 or sac, got {args.sb3_algos!r}")
        tasks = [t.strip().upper() for t in args.sb3_tasks.split(",") if t.strip()]
        for t in tasks:
            if t not in TASKS:
                raise ConfigError(f"--sb3-tasks: unknown task {t!r} (one of {', '.join(TASKS)})")
        f = full_length(args.sb3_full, tasks, algos,
                        range(_posint("sb3-seeds", args.sb3_seeds or "3")),
                        _posint("sb3-steps", args.sb3_steps or "100000"), overrides=args.set)
        if args.set:  # our stored runs are the protocol's: nothing to compare with
            print("--set given: no comparison with the stored protocol runs")
            return f, []
        return f, [full_length_table(f, stored_curves(DATA, tasks, algos, int(f["steps"].max())))]

    def steps():
        f = bench.step_costs(batch_size=batch(), reps=reps(), overrides=args.set)
        return f, [f, bench.step_ratios(f)]

    def scaling():
        f = bench.scaling(args.task, reps=reps())
        return f, [f]

    def allocator():
        f = bench.allocator_ab(reps=reps())
        return f, [bench.allocator_summary(f)]

    def fused():
        f = bench.fused_options(batch_size=batch(), reps=reps())
        return f, [f]

    def device_steps():
        f = bench.device_steps(_device(args.device), batch_size=batch(), reps=reps())
        return f, [f[["task", "variant", "device_name", "update_ms", "ratio", "paper_ratio"]]]

    return {"device_steps": device_steps, "options": options, "fused": fused, "allocator": allocator, "sb3": sb3, "sb3_full": sb3_full, "steps": steps,
            "scaling": scaling}


def cmd_bench(args: argparse.Namespace) -> int:
    for flag, run in _bench_modes(args).items():
        path = getattr(args, flag)
        if path is None:
            continue
        _check_writable(path.parent)
        frame, shown = run()
        atomic_write(path, frame.to_csv(index=False))
        for table in shown:
            print(table.to_string(index=False, float_format=lambda x: f"{x:.3f}"))
        print(f"wrote {path}")
        return 0

    if args.out is not None:
        _check_writable(args.out.parent)
    frame = bench_updates(args.task, batch_size=_posint("batch-size", args.batch_size),
                          reps=_posint("reps", args.reps), overrides=args.set)
    table = ratios(frame)
    print(table.to_string(index=False, float_format=lambda x: f"{x:.3f}"))
    if args.out is not None:
        table.insert(0, "overrides", " ".join(args.set))
        atomic_write(args.out, table.to_csv(index=False))
        print(f"wrote {args.out}")
    return 0


def cmd_train(args: argparse.Namespace) -> int:
    cls = config_class(args.algo)
    env_id = TASKS.get(args.env, args.env)
    base = cls(env_id=env_id, progress=not args.no_progress)
    config = with_overrides(base, [f"critic={args.critic}", f"steps={args.steps}",
                                   f"seed={args.seed}", f"device={_device(args.device)}",
                                   *args.set])
    _check_env(config.env_id)
    _check_writable(args.out)
    result = train(config)
    out = result.save(args.out)
    print(f"{result.status}: final return {result.final_return:.2f}, "
          f"{result.timing['cpu_s']:.1f} s CPU -> {out}/run.json")
    return 0


def cmd_rerun(args: argparse.Namespace) -> int:
    """Exit 0 when the rerun is bitwise identical to the stored result, else 1."""

    try:
        stored = read_result(args.file)
    except ResultsError as e:
        raise ConfigError(str(e)) from None
    try:
        config = config_from_dict(stored["config"])
    except (ConfigError, TypeError, KeyError, ValueError) as e:
        raise ConfigError(f"{args.file}: stored config not usable here ({e})") from None
    config = dataclasses.replace(config, progress=not args.no_progress)
    _check_env(config.env_id)
    print(f"rerunning {args.file}: {config.algo}-{config.critic} {config.env_id} "
          f"seed {config.seed}, {config.steps} steps", flush=True)
    new = train(config).to_json()
    diff = compare_runs(stored, new)
    if not diff:
        print(f"identical: {len(new['steps'])} evaluations (steps, returns, returns_std) and "
              f"status {new['status']!r} match bitwise")
        return 0
    print("differs from the stored result:\n  " + "\n  ".join(diff))
    prov = provenance_diff(stored.get("provenance", {}), new["provenance"])
    if prov:
        print("provenance, likely explanations:\n  " + "\n  ".join(prov))
    else:
        print("provenance is the same (code, package versions, CPU): not explained by it")
    return 1


def _check_env(env_id: str) -> None:
    with warnings.catch_warnings():  # e.g. "-v2 is out of date": the run warns again
        warnings.simplefilter("ignore")
        check_env(env_id)


def _check_writable(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as e:
        raise ConfigError(f"--out: cannot write to {str(out)!r} ({e.strerror})") from None


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.command == "train":
            return cmd_train(args)
        if args.command == "rerun":
            return cmd_rerun(args)
        if args.command == "reproduce":
            return cmd_reproduce(args)
        if args.command == "verify":
            return cmd_verify(args)
        if args.command == "diagnose":
            return cmd_diagnose(args)
        if args.command == "bench":
            return cmd_bench(args)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as e:
        print("interrupted", file=sys.stderr)
        return 143 if type(e).__name__ == "Terminated" else 130
    return 2
