"""What a run is: a spec's variants crossed with seeds, each keyed by its config, and the
result file it writes.

A spec (``bcda/specs/figN.toml``, our studies under ``specs/studies/``) lists tasks and
variants (algorithm, critic, ``set`` overrides). Each run is keyed by a hash of its config
and :data:`CODE_VERSION`, so two specs that share a run compute it once. Which fields enter
the key is said once, on each field (:func:`bcda.config.knob`). A result is one JSON file
under ``data/runs/``, written atomically with a checksum of its content.
"""

from __future__ import annotations

import hashlib
import json
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .config import Config, ConfigError, config_class, key_fields, with_overrides
from .envs import ABBR, TASKS
from .train import CODE_VERSION, atomic_write

SPEC_DIR = Path(__file__).parent / "specs"
RETIMES = "retimes"  # under data/: runs trained again on another CPU model, for their time


@dataclass(frozen=True)
class Variant:
    label: str
    algo: str
    critic: str
    set: dict[str, Any]
    tasks: tuple[str, ...] | None = None  # None: every task of the spec


@dataclass(frozen=True)
class Spec:
    """A figure or table: its tasks and variants (seeds and steps come from the protocol)."""

    name: str
    description: str
    tasks: tuple[str, ...]
    variants: tuple[Variant, ...]
    bcn_features: str | None = None
    """The broad-critic construction (``bcn.features``) of every BCN variant; None: today's
    default. A spec stored on the v1 critic names "v1", so its runs keep their keys."""

    def runs(self, steps: int = 100_000, seeds: int = 5,
             overrides: dict[str, Any] | None = None) -> list["Run"]:
        """The spec's runs; ``overrides`` (e.g. for quick checks) apply to every run."""
        out = []
        for task in self.tasks:
            for v in self.variants:
                if v.tasks is not None and task not in v.tasks:
                    continue
                pin = ({"bcn.features": self.bcn_features}
                       if self.bcn_features and v.critic == "bcn" else {})
                for seed in range(seeds):
                    base = config_class(v.algo)(env_id=TASKS.get(task, task), progress=False)
                    cfg = with_overrides(base, {"critic": v.critic, "steps": steps, "seed": seed,
                                                **pin, **(overrides or {}), **v.set})
                    out.append(Run(self.name, v.label, cfg))
        return out


def spec_names() -> list[str]:
    """The paper's specs (one per figure): what ``reproduce`` runs without ``--only``."""
    return sorted(p.stem for p in SPEC_DIR.glob("*.toml"))


def study_names() -> list[str]:
    """Specs of our own studies (``specs/studies/``), run only when named in ``--only``."""
    return sorted(p.stem for p in (SPEC_DIR / "studies").glob("*.toml"))


def archive_names() -> list[str]:
    """Specs of superseded results (``specs/archive/``, e.g. ``fig3_v1``): loadable, and
    run only when named in ``--only``."""
    return sorted(p.stem for p in (SPEC_DIR / "archive").glob("*.toml"))


def load_spec(name: str) -> Spec:
    """The spec of a figure, a study or an archived result, e.g. ``load_spec("fig6")``."""
    for folder in (SPEC_DIR, SPEC_DIR / "studies", SPEC_DIR / "archive"):
        path = folder / f"{name}.toml"
        if path.exists():
            break
    else:
        raise ConfigError(f"spec: unknown name {name!r}; accepted: "
                          f"{', '.join(spec_names() + study_names() + archive_names())}")
    d = tomllib.loads(path.read_text())
    variants = tuple(Variant(v["label"], v["algo"], v["critic"], dict(v.get("set", {})),
                             tuple(v["tasks"]) if "tasks" in v else None)
                     for v in d["variants"])
    return Spec(name, d["description"], tuple(d["tasks"]), variants, d.get("bcn_features"))


def config_key(config: Config) -> str:
    """Hash of everything that determines a run's numbers: its config without the fields
    whose :func:`bcda.config.knob` keeps them out, plus :data:`CODE_VERSION`."""
    d = key_fields(type(config), config.to_dict())
    if config.critic != "bcn":
        del d["bcn"]  # the broad-critic settings cannot change an MLP run
    else:
        d["bcn"] = key_fields(type(config.bcn), d["bcn"])
        if config.bcn.ensemble == 1:
            del d["bcn"]["ensemble_q"]  # nor can the combination of a single BCN
    d["code_version"] = CODE_VERSION
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Run:
    """One (config, seed) cell of a spec."""

    spec: str
    label: str
    config: Config

    @property
    def key(self) -> str:
        return config_key(self.config)

    @property
    def name(self) -> str:
        c = self.config
        return f"{ABBR.get(c.env_id, c.env_id)}-{c.algo}-{c.critic}-s{c.seed}-{self.key}"

    def path(self, data: Path) -> Path:
        return Path(data) / "runs" / f"{self.name}.json"


def cpu_slug(cpu: str) -> str:
    """A file-name form of a CPU model name, with a hash of the whole name (two names that
    differ only in punctuation stay apart): "Intel(R) Xeon(R) Processor @ 2.00GHz" ->
    "intel-xeon-processor-2.00ghz-" and six hex digits."""
    s = re.sub(r"[^a-z0-9.]+", "-", re.sub(r"\((r|tm)\)", "", cpu.lower())).strip("-")
    return f"{s[:48] or 'cpu'}-{hashlib.sha256(cpu.encode()).hexdigest()[:6]}"


@dataclass(frozen=True)
class Retime(Run):
    """A stored run trained again on the CPU model ``cpu``, for its time only. Its result
    file (``data/retimes/NAME@CPU.json``) is a whole result with the run's key; it is
    trained from the spec's config of today (a broad critic on today's rounding path,
    ``bcn.fused``), so its curve may differ from the stored one, which the curves
    keep using (:meth:`bcda.results.SpecResults.retimes`)."""

    cpu: str = ""

    @property
    def name(self) -> str:
        return f"{super().name}@{cpu_slug(self.cpu)}"

    def path(self, data: Path) -> Path:
        return Path(data) / RETIMES / f"{self.name}.json"


def checksum(payload: dict[str, Any]) -> str:
    body = {k: v for k, v in payload.items() if k != "sha256"}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


def result_text(result, key: str) -> str:
    """The content of one result file: the run, its key and code version, and a checksum."""
    payload = {"key": key, "code_version": CODE_VERSION, **result.to_json()}
    payload["sha256"] = checksum(payload)
    return json.dumps(payload, separators=(",", ":"), allow_nan=True)


def write_result(path: Path, result, key: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, result_text(result, key))


def checkpoint_path(result_path: Path) -> Path:
    """Where the run of a result file keeps its checkpoint: ``data/checkpoints/NAME.pt``."""
    return result_path.parent.parent / "checkpoints" / f"{result_path.stem}.pt"
