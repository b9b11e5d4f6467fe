"""Configs: defaults from the paper, validation with clear messages, safe value parsing."""

import math

import pytest
from hypothesis import example, given, strategies as st

from bcda.config import (BCNConfig, ConfigError, DDPGConfig, SACConfig, TD3Config,
                         config_from_dict, parse_lam, with_overrides)


def test_paper_values_are_the_defaults():
    b = BCNConfig()
    assert (b.feature_nodes, b.enhancement_nodes, b.shrink, b.lam) == (10, 500, 0.8, 2**-30)
    c = DDPGConfig()
    assert (c.tau, c.steps, c.eval_every, c.hidden) == (0.005, 100_000, 500, (256, 256))
    assert (c.n_critics, c.policy_delay, c.target_policy_noise) == (1, 1, 0.0)
    t = TD3Config()
    assert (t.n_critics, t.policy_delay, t.target_policy_noise, t.target_noise_clip) == (2, 2, 0.2, 0.5)


@pytest.mark.parametrize("text,value", [("2**-20", 2**-20), (" 2 ** -30 ", 2**-30),
                                        ("2**(-40)", 2**-40), ("1e-3", 1e-3), (0.5, 0.5), (3, 3.0)])
def test_parse_lam_accepts_numbers_and_powers_of_two(text, value):
    assert parse_lam(text) == value


@pytest.mark.parametrize("bad", ["__import__('os').system('id')", "2**-20; 1", "nan", "inf",
                                 "-1", "0", "2**", "lam", "", float("nan"), float("inf"), -1e-3,
                                 True, None, [1]])
def test_parse_lam_rejects_with_the_parameter_name(bad):
    with pytest.raises(ConfigError, match="^lam: expected"):
        parse_lam(bad)


@given(st.text(max_size=30))
@example("0\x1f")  # Unicode whitespace float() refuses (found by this test)
@example("\u0663")  # a Unicode digit
def test_parse_lam_never_raises_anything_else(text):
    try:
        x = parse_lam(text)
    except ConfigError:
        return
    assert math.isfinite(x) and x > 0


@pytest.mark.parametrize("kwargs,name", [
    (dict(steps=0), "steps"), (dict(steps=1000, learning_starts=5000), "steps"),
    (dict(seed=1.5), "seed"), (dict(seed=-1), "seed"), (dict(critic="gp"), "critic"),
    (dict(gamma=1.5), "gamma"), (dict(hidden=(0,)), "hidden"),
])
def test_bad_top_level_values_are_refused(kwargs, name):
    with pytest.raises(ConfigError, match=f"^{name}:"):
        DDPGConfig(**kwargs)


@pytest.mark.parametrize("kwargs,name", [
    (dict(enhancement_nodes=-1), "bcn.enhancement_nodes"), (dict(dropout=-0.1), "bcn.dropout"),
    (dict(ensemble=0), "bcn.ensemble"), (dict(ensemble_q="mean"), "bcn.ensemble_q"),
    (dict(actor_lr=0.0), "bcn.actor_lr"), (dict(actor_lr="fast"), "bcn.actor_lr"),
    (dict(lam=0.0), "lam"), (dict(lam=float("nan")), "lam"),
    (dict(il="sometimes"), "bcn.il"), (dict(il="fixed"), "bcn.il_"),
])
def test_bad_bcn_values_are_refused(kwargs, name):
    with pytest.raises(ConfigError, match=f"^{name}"):
        BCNConfig(**kwargs)


def test_overrides_convert_types_and_reach_the_bcn():
    c = with_overrides(TD3Config(), ["batch_size=64", "bcn.lam=2**-20", "hidden=64,64",
                                     "progress=false", "bcn.il=fixed", "bcn.il_enhancement_nodes=100"])
    assert c.batch_size == 64 and c.bcn.lam == 2**-20 and c.hidden == (64, 64)
    assert c.progress is False and c.bcn.il_enhancement_nodes == 100
    assert isinstance(c, TD3Config)


@pytest.mark.parametrize("item,match", [("nope=1", "unknown key"), ("bcn.nope=1", "unknown key"),
                                        ("batch_size=big", "batch_size: expected an integer"),
                                        ("batch_size", "key=value"), ("gamma=0.9x", "gamma")])
def test_bad_overrides_are_refused(item, match):
    with pytest.raises(ConfigError, match=match):
        with_overrides(DDPGConfig(), [item])


def test_config_round_trips_through_its_dict():
    c = with_overrides(SACConfig(env_id="HalfCheetah-v5", critic="bcn"), ["bcn.ensemble=3"])
    assert config_from_dict(c.to_dict()) == c


def test_named_bcn_rules_set_their_fields_and_refuse_contradictions():
    lit = with_overrides(DDPGConfig(critic="bcn"), ["bcn.rule=paper-literal"]).bcn
    assert (lit.fit, lit.windows, lit.enh_scale, lit.policy_weights) == ("batch", 1, "max", "online")
    assert (lit.feature_nodes, lit.enhancement_nodes, lit.lam) == (10, 500, 2**-30)
    assert BCNConfig().rule == "default" and BCNConfig().fit == "accumulate"
    with pytest.raises(ConfigError, match="bcn.fit: expected 'batch' under bcn.rule='paper-literal'"):
        with_overrides(DDPGConfig(), ["bcn.rule=paper-literal", "bcn.fit=accumulate"])
    with pytest.raises(ConfigError, match="bcn.rule: expected one of"):
        with_overrides(DDPGConfig(), ["bcn.rule=best"])
    # hand-setting a rule field leaves the named rule, and says so
    assert with_overrides(DDPGConfig(), ["bcn.fit=batch"]).bcn.rule == "custom"
    assert with_overrides(DDPGConfig(), ["bcn.lam=2**-20"]).bcn.rule == "default"


def test_bcda_ddpg_has_a_pessimistic_pair_and_the_twin_algorithms_one_bcn_per_twin():
    assert (DDPGConfig().bcn.ensemble, DDPGConfig().bcn.ensemble_q) == (2, "min")
    assert DDPGConfig(critic="bcn").policy_lr == 1e-4 and DDPGConfig().policy_lr == 3e-4
    assert TD3Config(critic="bcn").policy_lr == SACConfig(critic="bcn").policy_lr == 3e-4
    assert with_overrides(DDPGConfig(critic="bcn"), ["bcn.rule=paper-literal"]).policy_lr == 3e-4
    assert with_overrides(DDPGConfig(critic="bcn"), ["bcn.actor_lr=2**-12"]).policy_lr == 2**-12
    assert TD3Config().bcn.ensemble == SACConfig().bcn.ensemble == 1
    assert with_overrides(DDPGConfig(), ["bcn.rule=paper-literal"]).bcn.ensemble == 1
    assert with_overrides(TD3Config(), ["bcn.rule=default"]).bcn.ensemble == 1
    # the ensemble is no rule field of 'default': Fig. 7's 5 BCNs keep the rule's name
    assert with_overrides(DDPGConfig(), ["bcn.ensemble=5"]).bcn.rule == "default"
    literal = with_overrides(DDPGConfig(), ["bcn.rule=paper-literal"])
    assert with_overrides(literal, ["bcn.ensemble=5"]).bcn.rule == "custom"


def test_the_actor_optimizer_uses_the_policy_learning_rate():
    import numpy as np

    from bcda.train import make_agent

    for cfg, lr in ((DDPGConfig(critic="bcn"), 1e-4), (DDPGConfig(), 3e-4),
                    (SACConfig(critic="bcn"), 3e-4)):
        agent = make_agent(cfg, 3, 1, -np.ones(1), np.ones(1))
        assert agent.actor_optimizer.param_groups[0]["lr"] == lr
