"""Run configurations: one frozen dataclass per algorithm, plus the broad-critic knobs.

Where the paper states a value it is used and cited; elsewhere the standard value of
public baselines (``REFERENCE.md`` §6) is used and named. Every field is validated in
``__post_init__`` so a bad value fails before any training starts, with a
:class:`ConfigError` that names the parameter and the accepted values.

Reading of "three-layer feed-forward, 256 hidden nodes per layer": three weight
layers, i.e. input -> 256 -> 256 -> output (``hidden=(256, 256)``), the standard
DDPG/TD3/SAC network of Fujimoto et al. and Haarnoja et al.
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from dataclasses import dataclass, field
from typing import Any


class ConfigError(ValueError):
    """A parameter has a value outside its accepted set. The message names both."""


# ASCII only: float() takes ASCII digits and spaces, and Unicode's \s also matches e.g. "\x1f"
_POW2 = re.compile(r"^\s*2\s*\*\*\s*\(?\s*([+-]?\d{1,4})\s*\)?\s*$", re.ASCII)
_FLOAT = re.compile(r"^\s*[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?\s*$", re.ASCII)


def parse_float(name: str, value: Any, *, positive: bool = False) -> float:
    """A finite float from a float, an int, a decimal string or a power of two ``"2**-N"``.

    Strings are matched by regular expressions, never evaluated.
    """
    if isinstance(value, bool):
        raise ConfigError(f"{name}: expected a number or '2**-N', got {value!r}")
    if isinstance(value, (int, float)):
        x = float(value)
    elif isinstance(value, str) and (m := _POW2.match(value)):
        try:
            x = 2.0 ** int(m.group(1))
        except OverflowError:
            x = math.inf
    elif isinstance(value, str) and _FLOAT.match(value):
        x = float(value)
    else:
        raise ConfigError(f"{name}: expected a number or '2**-N', got {value!r}")
    if not math.isfinite(x) or (positive and x <= 0):
        need = "a finite number > 0" if positive else "a finite number"
        raise ConfigError(f"{name}: expected {need}, got {value!r}")
    return x


def parse_bool(name: str, value: Any) -> bool:
    """A bool, 0/1, or one of the strings true/false, yes/no, on/off, 1/0."""
    if isinstance(value, bool):
        return value
    if isinstance(value, int) and value in (0, 1):
        return bool(value)
    if isinstance(value, str):
        low = value.strip().lower()
        if low in ("true", "yes", "on", "1"):
            return True
        if low in ("false", "no", "off", "0"):
            return False
    raise ConfigError(f"{name}: expected true or false, got {value!r}")


def parse_lam(value: Any) -> float:
    """Ridge regularisation: a finite float > 0, given as a number or ``"2**-N"``."""
    return parse_float("lam", value, positive=True)


def _check(cond: bool, name: str, accepted: str, value: Any) -> None:
    if not cond:
        raise ConfigError(f"{name}: expected {accepted}, got {value!r}")


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


KEY_RULES = ("always", "rounding", "never")
"""Whether a field enters the run key: 'always' (it changes what is computed), 'rounding'
(the same sums rounded differently, like ``threads``: a stored run of either setting
stands for the run; each result records its setting) or 'never' (display only)."""


def knob(default: Any, *, key: str = "always", before: Any = dataclasses.MISSING,
         cost: bool = False) -> Any:
    """A config field and its rules, the one place they are set: ``key`` (:data:`KEY_RULES`);
    ``before``, for a field added after results were stored, the behaviour those results
    had: a stored config without it reads as ``before``, and at that value the field stays
    out of the run key, so adding a knob orphans no run; ``cost``, whether a broad-critic
    field sets the run's cost per step (its nodes, fit, incremental learning or path)."""
    assert key in KEY_RULES, key
    meta = {"key": key, "cost": cost}
    if before is not dataclasses.MISSING:
        meta["before"] = before
    return field(default=default, metadata=meta)


def key_fields(cls: type, d: dict[str, Any]) -> dict[str, Any]:
    """``d`` (a config dict of ``cls``) without the fields that stay out of its run key."""
    out = dict(d)
    for f in dataclasses.fields(cls):
        rule = f.metadata.get("key", "always")
        if rule != "always" or ("before" in f.metadata and out.get(f.name) == f.metadata["before"]):
            out.pop(f.name, None)
    return out


def added_later(cls: type) -> dict[str, Any]:
    """Fields of ``cls`` added after results were stored, with the value they read as."""
    return {f.name: f.metadata["before"] for f in dataclasses.fields(cls)
            if "before" in f.metadata}


def cost_fields(cls: type) -> tuple[str, ...]:
    """Fields of ``cls`` that set a run's cost per step (``knob(cost=True)``)."""
    return tuple(f.name for f in dataclasses.fields(cls) if f.metadata.get("cost"))


def rounding_fields(cls: type) -> tuple[str, ...]:
    """Fields of ``cls`` that change the rounding only (``knob(key="rounding")``)."""
    return tuple(f.name for f in dataclasses.fields(cls) if f.metadata.get("key") == "rounding")


PAPER_LITERAL: dict[str, Any] = {
    "fit": "batch", "windows": 1, "action_windows": 0, "enh_scale": "max",
    "policy_weights": "online", "solve_every": 1, "ensemble": 1, "actor_lr": None}
"""Algorithm 1 read literally: a ridge fit on each minibatch alone, one window of 10
feature nodes (no action windows), BLS's max-scaled enhancement nodes, the actor on the
online weights of one BCN, at the algorithm's own actor learning rate. With
``features="v2"`` its nodes carry the random biases of Eq. (3) and (5)."""

FEATURES = ("v1", "v2", "v3", "v4")
"""Constructions of the broad critic's nodes (``bcn.features``): 'v1' as first stored (no
node biases, no intercept, scales from the first minibatch); 'v2' (the default) with random
biases, an intercept and warm-up scales, on tanh feature nodes; 'v3' 'v2' on BLS's linear
feature nodes and max-scaled enhancement nodes: a closer fit on random-policy data, but its
linear windows repeat one another's span, so its Gram matrix is singular (the method page);
'v4' 'v2''s nodes on the state alone, with the action entering through ``action_terms``
only: ``Q = v(s) + g(s)^T a + a^T M a``, so that the fit of Q's state dependence cannot
bend dQ/da (the capability page's value-bowl probe)."""

CONSTRUCTIONS: dict[str, dict[str, Any]] = {
    "v1": {"action_windows": 0, "feature_act": "tanh", "enh_scale": "std"},
    "v2": {"feature_act": "tanh", "enh_scale": "std"},
    "v3": {"feature_act": "linear", "enh_scale": "max"},
    "v4": {"feature_act": "tanh", "enh_scale": "std", "action_windows": 0, "action_terms": 50},
}
"""The node fields each construction implies: what ``--set bcn.features=NAME`` sets unless
they are given too, or pinned by the rule (Algorithm 1's max scaling)."""

CONSTRUCTION_FIXED: dict[str, tuple[str, ...]] = {
    "v1": ("action_windows", "feature_act"), "v2": ("feature_act",),
    "v3": ("feature_act", "enh_scale"), "v4": ("feature_act", "action_windows")}
"""The fields of :data:`CONSTRUCTIONS` a construction requires (the others are defaults)."""

BCN_RULES: dict[str, dict[str, Any]] = {
    "paper-literal": PAPER_LITERAL,
    # Accumulated statistics, 10 windows, the actor on the Polyak-averaged weights, a solve
    # every 4 fits (evidence: the book's diagnostics page); the enhancement scaling is the
    # construction's (CONSTRUCTIONS: std under v1 and v2, max under v3). The
    # ensemble is not part of the rule: BCDA-DDPG's default is a pessimistic pair of BCNs
    # (ensemble=2, ensemble_q="min") and a slower actor (actor_lr=1e-4); BCDA-TD3 and
    # BCDA-SAC have twin critics already and keep their algorithm's actor.
    "default": {"fit": "accumulate", "windows": 10, "policy_weights": "target", "solve_every": 4},
    "custom": {},
}
"""Named training rules of the broad critic; ``bcn.rule=NAME`` selects one."""


@dataclass(frozen=True)
class BCNConfig:
    """Broad critic network (Section II-B, Fig. 1). Used when ``critic="bcn"``.

    The defaults are the rule ``"default"`` of :data:`BCN_RULES`; ``rule="paper-literal"``
    is Algorithm 1 as written (see the book's method and diagnostics pages).
    """

    rule: str = knob("default", cost=True)
    """Training rule these fields implement: 'default', 'paper-literal' or 'custom' (any)."""
    features: str = knob("v2", before="v1", cost=True)
    """Node construction (:data:`CONSTRUCTIONS`): 'v2' (random biases at each pre-activation's
    scale, Eq. (3) and (5); an intercept column in A; input and enhancement scales from the
    whole warm-up buffer; tanh feature nodes), 'v3' ('v2' on linear feature nodes and
    max-scaled enhancement nodes, as in BLS) or 'v1' (no biases or intercept, scales from
    the first minibatch: the critic of the first stored runs, which cannot fit a constant)."""
    action_windows: int = knob(10, before=0, cost=True)
    """Extra windows of ``feature_nodes`` fed by the action alone, so the nodes resolve how
    Q depends on a (the capability tests); 0 under 'v1' and Algorithm 1."""
    state_windows: int = knob(0, before=0, cost=True)
    """Windows of ``feature_nodes`` fed by the state alone, with ``state_enhancement_nodes``
    fed by them alone: a part of A that is a function of s, so that the fit of Q's state
    dependence (its largest part once a policy learns) need not lean on nodes that move
    with a, whose residual then bends dQ/da (the capability page's value-bowl probe)."""
    state_enhancement_nodes: int = knob(0, before=0, cost=True)
    """Enhancement nodes fed by the state windows alone (with ``state_windows``)."""
    action_terms: int = knob(0, before=0, cost=True)
    """Random nodes of the state whose products with the action enter A, with the action's
    own squares and cross products: Q to second order in a around each state, so that dQ/da
    is fitted directly (0: none; the capability page's value-bowl probe)."""
    action_centre: str = knob("none", before="none")
    """What the action terms' action is measured from: 'none' (the action itself) or
    'target_policy' (``a - pi_t(s)``, the target actor's action: the terms then vary with
    the exploration around the policy, not with the state through the policy's action, so
    that the fit of the state part cannot leak into them; TD3 and DDPG only)."""
    constant_inputs: str = knob("clamp", before="clamp")
    """How the input standardisation treats an input constant on the calibration data:
    'clamp' (its standard deviation floored at 1e-6, as stored runs had: a value it takes
    later, such as InvertedDoublePendulum's constraint force at the rail or Ant's contact
    forces, enters the random layers about 1e6 times too large) or 'unit' (kept at its raw
    scale, as the MLP critic sees it)."""
    feature_nodes: int = knob(10, cost=True)
    """Feature-mapping nodes per window (paper: 10)."""
    windows: int = knob(10, cost=True)
    """Feature windows (paper's 10 feature nodes = 1 window of 10; original BLS uses 10)."""
    enhancement_nodes: int = knob(500, cost=True)
    """Enhancement nodes (paper: 500)."""
    shrink: float = 0.8
    """Shrinkage of the enhancement pre-activation (paper: 0.8)."""
    lam: float = 2**-30
    """Ridge regularisation lambda of Eq. (9) (paper: 2**-30)."""
    fit: str = knob("accumulate", cost=True)
    """What each ridge fit sees: 'batch' (Algorithm 1: the minibatch alone) or 'accumulate'
    (every minibatch so far, exponentially forgotten by ``forget``)."""
    forget: float = 0.99
    """fit='accumulate': weight of the past statistics per fit (memory ~ 1/(1-forget) batches)."""
    solve_every: int = knob(4, cost=True)
    """fit='accumulate': re-solve W every this many fits (statistics update on every fit);
    ignored by fit='batch', where every fit is a fresh solve."""
    action_scale: float = 1.0
    """Input scaling of the action: its standardised value is multiplied by this before the
    random layers, so that the nodes vary faster with a than with s (1: plain scaling)."""
    policy_weights: str = "target"
    """Which output weights the actor ascends: 'online' (Algorithm 1) or 'target'."""
    precision: str = knob("float32", cost=True)
    """Dtype of the node outputs in forward passes: 'float32' or 'float64' (ridge: float64)."""
    feature_act: str = "tanh"
    """Feature map theta of Eq. (3): 'tanh' ('v1', 'v2') or 'linear' (authors' BLS; 'v3')."""
    enh_scale: str = "std"
    """Enhancement scaling: 'std' (shrink / per-node std; the default rule under 'v1' and
    'v2') or 'max' (BLS: shrink / max|pre|; 'v3', Algorithm 1)."""
    dropout: float = 0.0
    """Dropout rate on enhancement nodes during the fit (Section III-C; paper: 0.2)."""
    ensemble: int = 2
    """BCNs per critic, with independent random layers, each fitted to the same targets
    (Section III-C; the paper's Fig. 7: 5). Default 2, combined by ``ensemble_q="min"``:
    BCDA-DDPG's pessimistic pair. TD3 and SAC default to 1 (twin critics)."""
    actor_lr: float | None = knob(1e-4, before=None)
    """Adam learning rate of the actor trained against this critic; None: the algorithm's
    ``actor_lr`` (3e-4). BCDA-DDPG's default 1e-4 (with the faster actor the policy found
    is lost within a few evaluations: the method page). TD3 and SAC default to None."""
    ensemble_q: str = "min"
    """How the members' Q-values combine, for the target and the actor alike: 'min' (the
    pessimistic pair, TD3's clipped double Q inside one critic) or 'median' (Section III-C)."""
    il: str = knob("none", cost=True)
    """Incremental learning: 'none', 'fixed' (add nodes at il_step) or 'validation'."""
    il_step: int = knob(20_000, cost=True)
    """Environment step at which 'fixed' IL adds nodes (unstated in the paper)."""
    il_feature_nodes: int = knob(0, cost=True)
    """Feature nodes added per IL event (Fig. 8 schemes: 5 or 10)."""
    il_enhancement_nodes: int = knob(0, cost=True)
    """Enhancement nodes added per IL event (Fig. 8 schemes: 100 or 300)."""
    recalibrate_every: int = knob(0, before=0, cost=True)
    """Env steps between recalibrations of the nodes (0: never, the stored runs): the input
    and enhancement scales, frozen on the warm-up, are measured again on
    ``recalibrate_window`` transitions of the buffer the fits sample (by then mostly the
    policy's), and the output weights refitted to the Q they had there."""
    recalibrate_window: int = knob(25_600, before=25_600)
    """Transitions, drawn from the whole buffer, that a recalibration measures and refits on."""
    il_every: int = 1000
    """'validation' IL: fits between checks of the held-out loss."""
    il_max_events: int = 3
    """'validation' IL: most node additions in one run."""
    fused: bool = knob(True, key="rounding", before=False, cost=True)
    """Fast path, the same maths rounded differently: all feature windows in one matrix
    product, and only the lower triangle of the Gram matrix (all the Cholesky solve reads)
    for fit='accumulate'. ``False``: the straightforward reference path. Like ``threads``
    it changes the rounding only, so it stays out of the run key; runs stored before it
    read as ``False``."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "lam", parse_lam(self.lam))
        object.__setattr__(self, "shrink", parse_float("bcn.shrink", self.shrink, positive=True))
        object.__setattr__(self, "action_scale",
                           parse_float("bcn.action_scale", self.action_scale, positive=True))
        _check(self.features in FEATURES, "bcn.features", "'v1', 'v2', 'v3' or 'v4'",
               self.features)
        _check(self.constant_inputs in ("clamp", "unit"), "bcn.constant_inputs",
               "'clamp' or 'unit'", self.constant_inputs)
        for name in CONSTRUCTION_FIXED[self.features]:
            value = CONSTRUCTIONS[self.features][name]
            _check(getattr(self, name) == value, f"bcn.{name}",
                   f"{value!r} under bcn.features={self.features!r}", getattr(self, name))
        for name in ("feature_nodes", "windows", "action_windows", "enhancement_nodes",
                     "state_windows", "state_enhancement_nodes",
                     "action_terms", "il_feature_nodes", "recalibrate_every",
                     "il_enhancement_nodes", "il_step", "il_max_events"):
            v = getattr(self, name)
            _check(_is_int(v) and v >= 0, f"bcn.{name}", "an integer >= 0", v)
        _check(self.features != "v4" or self.action_terms >= 1, "bcn.action_terms",
               "an integer >= 1 under bcn.features='v4' (its only path from the action)",
               self.action_terms)
        _check(self.action_centre in ("none", "target_policy"), "bcn.action_centre",
               "'none' or 'target_policy'", self.action_centre)
        _check(self.action_centre == "none" or (self.action_terms >= 1 and self.il == "none"
                                                 and self.recalibrate_every == 0),
               "bcn.action_centre", "'none' without bcn.action_terms, or with incremental "
               "learning or recalibration", self.action_centre)
        _check(self.state_windows > 0 or self.state_enhancement_nodes == 0,
               "bcn.state_enhancement_nodes", "0 without bcn.state_windows",
               self.state_enhancement_nodes)
        _check(self.feature_nodes >= 1 and self.windows >= 1, "bcn.feature_nodes/windows",
               "integers >= 1", (self.feature_nodes, self.windows))
        _check(_is_int(self.recalibrate_window) and self.recalibrate_window >= 1,
               "bcn.recalibrate_window", "an integer >= 1", self.recalibrate_window)
        _check(_is_int(self.il_every) and self.il_every >= 1, "bcn.il_every", "an integer >= 1",
               self.il_every)
        _check(_is_int(self.solve_every) and self.solve_every >= 1, "bcn.solve_every",
               "an integer >= 1", self.solve_every)
        _check(_is_int(self.ensemble) and self.ensemble >= 1, "bcn.ensemble", "an integer >= 1",
               self.ensemble)
        if self.actor_lr is not None:
            object.__setattr__(self, "actor_lr",
                               parse_float("bcn.actor_lr", self.actor_lr, positive=True))
        _check(self.ensemble_q in ("min", "median"), "bcn.ensemble_q", "'min' or 'median'",
               self.ensemble_q)
        _check(isinstance(self.fused, bool), "bcn.fused", "true or false", self.fused)
        d = self.dropout
        _check(isinstance(d, (int, float)) and not isinstance(d, bool) and 0 <= d < 1,
               "bcn.dropout", "a rate in [0, 1)", d)
        _check(self.feature_act in ("tanh", "linear"), "bcn.feature_act", "'tanh' or 'linear'",
               self.feature_act)
        _check(self.rule in BCN_RULES, "bcn.rule", f"one of {', '.join(BCN_RULES)}", self.rule)
        for name, value in BCN_RULES[self.rule].items():
            _check(getattr(self, name) == value, f"bcn.{name}",
                   f"{value!r} under bcn.rule={self.rule!r}", getattr(self, name))
        _check(self.precision in ("float32", "float64"), "bcn.precision",
               "'float32' or 'float64'", self.precision)
        _check(self.fit in ("batch", "accumulate"), "bcn.fit", "'batch' or 'accumulate'", self.fit)
        _check(isinstance(self.forget, (int, float)) and 0 <= self.forget < 1, "bcn.forget",
               "a number in [0, 1)", self.forget)
        _check(self.policy_weights in ("online", "target"), "bcn.policy_weights",
               "'online' or 'target'", self.policy_weights)
        _check(self.enh_scale in ("max", "std"), "bcn.enh_scale", "'max' or 'std'", self.enh_scale)
        _check(self.il in ("none", "fixed", "validation"), "bcn.il",
               "'none', 'fixed' or 'validation'", self.il)
        if self.il != "none":
            _check(self.il_feature_nodes + self.il_enhancement_nodes > 0, "bcn.il_*_nodes",
                   "at least one node to add when il != 'none'",
                   (self.il_feature_nodes, self.il_enhancement_nodes))


BCN_ADDED_LATER: dict[str, Any] = added_later(BCNConfig)
"""BCN fields added after results were first stored, with the value a stored config
without them is read with (``bcn.features``: 'v1')."""

CRITICS = ("mlp", "bcn")


@dataclass(frozen=True)
class Config:
    """Fields shared by every algorithm. Use a subclass: DDPGConfig, TD3Config, SACConfig."""

    algo: typing.ClassVar[str] = ""

    env_id: str = "InvertedPendulum-v5"
    """Gymnasium environment id (paper: MuJoCo tasks via Gym; we use the -v5 versions)."""
    steps: int = 100_000
    """Environment steps in the run (paper: 100,000)."""
    seed: int = 0
    """Seed of torch, numpy, the environment and its action space."""
    critic: str = "mlp"
    """'mlp' (the original algorithm) or 'bcn' (its BCDA variant)."""
    hidden: tuple[int, ...] = (256, 256)
    """Hidden widths of every DNN (paper: 'three-layer, 256 hidden nodes', read as 256-256)."""
    batch_size: int = 256
    """Minibatch size B of Algorithm 1 (unstated; standard 256)."""
    gamma: float = 0.99
    """Discount factor (unstated; standard 0.99)."""
    tau: float = 0.005
    """Target update rate of Eq. (14)-(15): rho = 1 - tau (paper's 'learning rate' 0.005)."""
    actor_lr: float = 3e-4
    """Adam learning rate of the actor (unstated; standard 3e-4)."""
    critic_lr: float = 3e-4
    """Adam learning rate of an MLP critic (unstated; standard 3e-4). Unused by the BCN."""
    buffer_size: int = 1_000_000
    """Replay capacity (unstated; standard 1e6, i.e. the whole 100k-step run)."""
    learning_starts: int = 5_000
    """Random-action warm-up T of Algorithm 1 (unstated; standard 1e3-25e3: 5e3)."""
    eval_every: int = 500
    """Steps between evaluations (paper: 500)."""
    eval_episodes: int = 5
    """Noise-free episodes per evaluation, run as one vectorised batch (unstated)."""
    threads: int = knob(1, key="rounding")
    """torch.set_num_threads for the run."""
    precision: str = knob("float32", before="float32")
    """Matrix products of the DNNs (actor, MLP critic): 'float32' or 'bfloat16' (CPU
    autocast; weights, gradients and Adam state stay float32; the BCN and its float64 ridge
    solve are never affected). bfloat16 is faster on CPUs with AMX or AVX-512 BF16; its
    returns are not yet shown equal, so it is not the default."""
    fused_adam: bool = knob(False, before=False)
    """Adam's fused kernel for every optimizer: the same update, rounded differently (~1e-8),
    and faster. Off keeps runs bitwise comparable with the committed results."""
    device: str = knob("cpu", before="cpu")
    """Where networks, replay minibatches and the broad critic's fit run: 'cpu' or 'cuda'
    ('cuda:N' for one of several GPUs). The ridge solve stays float64 on either."""
    progress: bool = knob(True, key="never")
    """Show a tqdm progress bar."""
    bcn: BCNConfig = field(default_factory=BCNConfig)
    """Broad critic settings (used when critic='bcn')."""

    def __post_init__(self) -> None:
        if isinstance(self.bcn, dict):
            object.__setattr__(self, "bcn", BCNConfig(**self.bcn))
        if isinstance(self.hidden, list):
            object.__setattr__(self, "hidden", tuple(self.hidden))
        _check(self.critic in CRITICS, "critic", "'mlp' or 'bcn'", self.critic)
        _check(self.precision in ("float32", "bfloat16"), "precision",
               "'float32' or 'bfloat16'", self.precision)
        _check(isinstance(self.fused_adam, bool), "fused_adam", "true or false",
               self.fused_adam)
        _check(isinstance(self.device, str) and re.fullmatch(r"cpu|cuda(:\d+)?", self.device)
               is not None, "device", "'cpu', 'cuda' or 'cuda:N'", self.device)
        _check(isinstance(self.env_id, str) and bool(self.env_id), "env_id",
               "a Gymnasium id", self.env_id)
        _check(_is_int(self.seed) and 0 <= self.seed < 2**32, "seed", "an integer in [0, 2**32)",
               self.seed)
        for name in ("batch_size", "buffer_size", "eval_every", "eval_episodes", "threads"):
            v = getattr(self, name)
            _check(_is_int(v) and v >= 1, name, "an integer >= 1", v)
        _check(_is_int(self.learning_starts) and self.learning_starts >= 0, "learning_starts",
               "an integer >= 0", self.learning_starts)
        _check(_is_int(self.steps) and self.steps > 0, "steps", "an integer > 0", self.steps)
        _check(self.steps > self.learning_starts, "steps",
               f"more than learning_starts={self.learning_starts}", self.steps)
        _check(self.steps >= self.batch_size, "steps", f"at least batch_size={self.batch_size}",
               self.steps)
        _check(len(self.hidden) >= 1 and all(_is_int(h) and h >= 1 for h in self.hidden),
               "hidden", "positive integers, e.g. 256,256", self.hidden)
        for name in ("gamma", "tau"):
            v = parse_float(name, getattr(self, name))
            _check(0 < v <= 1, name, "a number in (0, 1]", v)
            object.__setattr__(self, name, v)
        for name in ("actor_lr", "critic_lr"):
            object.__setattr__(self, name, parse_float(name, getattr(self, name), positive=True))

    @property
    def policy_lr(self) -> float:
        """The actor's Adam learning rate: ``bcn.actor_lr`` under a BCN critic, if set,
        else ``actor_lr``."""
        if self.critic == "bcn" and self.bcn.actor_lr is not None:
            return self.bcn.actor_lr
        return self.actor_lr

    def to_dict(self) -> dict[str, Any]:
        """Every field, nested BCN settings included, plus the algorithm name."""
        d = dataclasses.asdict(self)
        d["hidden"] = list(self.hidden)
        return {"algo": self.algo, **d}


@dataclass(frozen=True)
class DDPGConfig(Config):
    """DDPG (Lillicrap et al.) / BCDA-DDPG (Algorithm 1): TD3 with its three tricks off."""

    algo: typing.ClassVar[str] = "ddpg"

    exploration_noise: float = 0.1
    """Gaussian action noise, in units of max action (standard 0.1)."""
    policy_delay: int = 1
    """Critic updates per actor and target update (DDPG: 1)."""
    target_policy_noise: float = 0.0
    """Target policy smoothing noise (DDPG: none)."""
    target_noise_clip: float = 0.0
    """Clip of the smoothing noise (DDPG: none)."""
    n_critics: int = 1
    """Number of critics; the target takes their minimum (DDPG: 1)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        _check(_is_int(self.policy_delay) and self.policy_delay >= 1, "policy_delay",
               "an integer >= 1", self.policy_delay)
        _check(self.n_critics in (1, 2), "n_critics", "1 or 2", self.n_critics)
        for name in ("exploration_noise", "target_policy_noise", "target_noise_clip"):
            v = parse_float(name, getattr(self, name))
            _check(v >= 0, name, "a number >= 0", v)
            object.__setattr__(self, name, v)


@dataclass(frozen=True)
class TD3Config(DDPGConfig):
    """TD3 (Fujimoto et al.) / BCDA-TD3 (Section II-C, Eq. (16)): twin critics, delayed actor."""

    algo: typing.ClassVar[str] = "td3"

    policy_delay: int = 2
    """Critic updates per actor and target update (TD3 paper: 2)."""
    target_policy_noise: float = 0.2
    """Target policy smoothing noise, in units of max action (TD3 paper: 0.2)."""
    target_noise_clip: float = 0.5
    """Clip of the smoothing noise, in units of max action (TD3 paper: 0.5)."""
    n_critics: int = 2
    """Twin critics (TD3 paper: 2)."""
    bcn: BCNConfig = field(default_factory=lambda: BCNConfig(ensemble=1, actor_lr=None))
    """Broad critic settings: one BCN per twin (the paper's twin BCNs), TD3's actor."""


@dataclass(frozen=True)
class SACConfig(Config):
    """SAC (Haarnoja et al.) / BCDA-SAC (Section II-C, Eq. (17)-(18)): twin critics, auto alpha."""

    algo: typing.ClassVar[str] = "sac"

    alpha: float = 0.2
    """Initial entropy coefficient (tuned automatically when autotune)."""
    autotune: bool = True
    """Tune alpha toward target_entropy (paper: 'dynamically adjusted')."""
    alpha_lr: float = 3e-4
    """Adam learning rate of log(alpha) (standard 3e-4)."""
    target_entropy_scale: float = 1.0
    """Target entropy = -scale * dim(A) (standard scale 1)."""
    log_std_min: float = -5.0
    """Lower bound of the policy log-std (CleanRL's -5)."""
    log_std_max: float = 2.0
    """Upper bound of the policy log-std (standard 2)."""
    n_critics: int = 2
    """Twin critics (SAC: 2)."""
    bcn: BCNConfig = field(default_factory=lambda: BCNConfig(ensemble=1, actor_lr=None))
    """Broad critic settings: one BCN per twin (the paper's twin BCNs), SAC's actor."""

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "alpha", parse_float("alpha", self.alpha, positive=True))
        object.__setattr__(self, "alpha_lr", parse_float("alpha_lr", self.alpha_lr, positive=True))
        _check(self.n_critics == 2, "n_critics", "2 for SAC", self.n_critics)
        _check(self.bcn.action_centre == "none", "bcn.action_centre",
               "'none' for SAC (it has no target actor to measure the action from)",
               self.bcn.action_centre)
        _check(self.log_std_min < self.log_std_max, "log_std_min", "below log_std_max",
               self.log_std_min)


CONFIGS: dict[str, type[Config]] = {c.algo: c for c in (DDPGConfig, TD3Config, SACConfig)}


def config_class(algo: str) -> type[Config]:
    """The config dataclass of an algorithm name."""
    if algo not in CONFIGS:
        raise ConfigError(f"algo: expected one of {', '.join(CONFIGS)}, got {algo!r}")
    return CONFIGS[algo]


def _convert(name: str, text: str, typ: Any) -> Any:
    """Convert a ``--set`` string to the type of the field it sets."""
    if typ in (float, "float"):
        return parse_float(name, text)
    if typ in (bool, "bool"):
        return parse_bool(name, text)
    if typ in (int, "int"):
        t = text.strip().replace("_", "")
        if not re.fullmatch(r"[+-]?\d+", t):
            raise ConfigError(f"{name}: expected an integer, got {text!r}")
        return int(t)
    if typ in (str, "str"):
        return text
    if typing.get_origin(typ) in (typing.Union, types.UnionType) and type(None) in typing.get_args(typ):
        if text.strip().lower() == "none":
            return None
        inner = [t for t in typing.get_args(typ) if t is not type(None)]
        return _convert(name, text, inner[0])
    if typing.get_origin(typ) is tuple or typ == "tuple[int, ...]":
        parts = [p for p in text.replace(" ", "").split(",") if p]
        return tuple(_convert(name, p, int) for p in parts)
    raise ConfigError(f"{name}: cannot be set from the command line")


def with_overrides(config: Config, overrides: list[str] | dict[str, Any]) -> Config:
    """A copy of ``config`` with ``key=value`` overrides; ``bcn.lam=2**-20`` sets a BCN field.

    Values given as strings are converted to the field's type; unknown keys are refused.
    """
    items = (
        list(overrides.items())
        if isinstance(overrides, dict)
        else [_split(o) for o in overrides]
    )
    top: dict[str, Any] = {}
    bcn: dict[str, Any] = {}
    for key, value in items:
        target, cls, short = (bcn, BCNConfig, key[4:]) if key.startswith("bcn.") else (top, type(config), key)
        fields = {f.name: f for f in dataclasses.fields(cls)}
        if short not in fields or short == "bcn":
            known = ", ".join(sorted(f for f in fields if f != "bcn"))
            where = "bcn." if cls is BCNConfig else ""
            shown = key if key.isprintable() else repr(key)  # one line, whatever was typed
            raise ConfigError(f"--set {shown}: unknown key; accepted: {where}{{{known}}}")
        hints = typing.get_type_hints(cls)
        target[short] = _convert(key, value, hints[short]) if isinstance(value, str) else value
    rule_fields = set(PAPER_LITERAL)
    if "rule" not in bcn and rule_fields & set(bcn):
        rule = BCN_RULES[config.bcn.rule]
        if any(rule.get(k, v) != v for k, v in bcn.items() if k in rule_fields):
            bcn["rule"] = "custom"  # a hand-set rule field leaves the named rule
    if "rule" in bcn:  # a named rule sets its fields unless they are given too
        _check(bcn["rule"] in BCN_RULES, "bcn.rule", f"one of {', '.join(BCN_RULES)}", bcn["rule"])
        bcn = {**BCN_RULES[bcn["rule"]], **bcn}
    if bcn.get("features") in CONSTRUCTIONS:  # a construction sets its node fields, unless
        pinned = BCN_RULES[bcn.get("rule", config.bcn.rule)]  # given or the rule's own
        for k, v in CONSTRUCTIONS[bcn["features"]].items():
            if k not in pinned:
                bcn.setdefault(k, v)
    if bcn:
        top["bcn"] = dataclasses.replace(config.bcn, **bcn)
    return dataclasses.replace(config, **top)


def _split(item: str) -> tuple[str, str]:
    if "=" not in item:
        raise ConfigError(f"--set: expected key=value, got {item!r}")
    key, value = item.split("=", 1)
    return key.strip(), value


def config_from_dict(d: dict[str, Any]) -> Config:
    """Rebuild a config from :meth:`Config.to_dict` output (as stored in run.json)."""
    d = dict(d)
    cls = config_class(d.pop("algo"))
    d = {**added_later(cls), **d}
    try:
        d["bcn"] = BCNConfig(**{**BCN_ADDED_LATER, **d.get("bcn", {})})
    except ConfigError:
        if d.get("critic") != "mlp":
            raise
        d["bcn"] = BCNConfig()  # an MLP run's broad-critic block (of older rules) is unused
    d["hidden"] = tuple(d.get("hidden", (256, 256)))
    return cls(**d)
