"""The broad critic's mathematics: ridge solves, incremental learning, gradients, targets."""

import math

import numpy as np
import pytest
import torch

from bcda.bcn import BCN, gram_solve, ridge, ridge_add_columns, ridge_lstsq
from bcda.config import BCNConfig, ConfigError, DDPGConfig, SACConfig, with_overrides
from bcda.critics import BCNCritic

F64 = torch.float64


def cfg64(**kw):
    """The float64 reference path, for exact comparisons; a batch ridge and the actor on the
    online weights unless told."""
    return BCNConfig(**{"precision": "float64", "rule": "custom", "fit": "batch", "windows": 1,
                        "policy_weights": "online", "ensemble": 1, "actor_lr": None, "action_windows": 0,
                        **kw})


LITERAL = dict(rule="paper-literal", fit="batch", windows=1, action_windows=0, enh_scale="max",
               solve_every=1)


def _data(n, d, seed=0):
    g = torch.Generator().manual_seed(seed)
    x = torch.randn(n, d, generator=g, dtype=F64)
    y = torch.sin(x).sum(1) + 0.1 * torch.randn(n, generator=g, dtype=F64)
    return x, y


def _numpy_ridge(A, Y, lam):
    A, Y = A.numpy(), Y.numpy().reshape(len(A), -1)
    L = A.shape[1]
    aug = np.vstack([A, math.sqrt(lam) * np.eye(L)])
    rhs = np.vstack([Y, np.zeros((L, Y.shape[1]))])
    return np.linalg.lstsq(aug, rhs, rcond=None)[0]


@pytest.mark.parametrize("n,L", [(400, 60), (50, 300)])  # primal, dual
def test_ridge_matches_numpy_lstsq(n, L):
    g = torch.Generator().manual_seed(1)
    A = torch.randn(n, L, generator=g, dtype=F64)
    Y = torch.randn(n, 1, generator=g, dtype=F64)
    W, state = ridge(A, Y, 1e-3)
    assert state is not None and state.form == ("primal" if L <= n else "dual")
    np.testing.assert_allclose(W.numpy(), _numpy_ridge(A, Y, 1e-3), rtol=1e-8, atol=1e-10)


def test_primal_equals_dual():
    g = torch.Generator().manual_seed(2)
    for n, L in [(200, 80), (80, 200)]:
        A = torch.randn(n, L, generator=g, dtype=F64)
        Y = torch.randn(n, 1, generator=g, dtype=F64)
        Wp, _ = ridge(A, Y, 0.01, form="primal")
        Wd, _ = ridge(A, Y, 0.01, form="dual")
        torch.testing.assert_close(Wp, Wd, rtol=1e-9, atol=1e-10)


def test_tiny_lambda_on_collinear_bcn_features_is_finite_in_float64():
    net = BCN(5, cfg64(lam=2**-40, **LITERAL), torch.Generator().manual_seed(0))
    x, y = _data(5000, 5)
    net.fit(x, y)
    assert net.weight.dtype == F64
    assert torch.isfinite(net.weight).all()
    A = net.features(x)
    sv = torch.linalg.svdvals(A)
    assert sv[0] / sv[-1] > 1e5  # badly conditioned, as REFERENCE §5 says
    assert net.weight.norm() > 1e3  # ... which the tiny lambda lets into W
    assert torch.isfinite(net(x)).all()


def test_ridge_falls_back_to_svd_when_cholesky_fails():
    A = torch.ones(20, 5, dtype=F64)  # rank 1, lam too small for float64 Cholesky
    Y = torch.arange(20, dtype=F64)[:, None]
    W, state = ridge(A, Y, 1e-300)
    torch.testing.assert_close(W, ridge_lstsq(A, Y, 1e-300))
    assert torch.isfinite(W).all()


def test_a_gram_singular_to_rounding_is_solved_at_minimum_norm():
    """Fig. 6's lambda = 2**-40 on A^T A: below float64's resolution, Cholesky fails and the
    solve is the pseudo-inverse's (what the arm then computes); a resolved lambda factorises."""
    g = torch.Generator().manual_seed(0)
    A = 100 * torch.randn(200, 8, dtype=F64, generator=g)
    A = torch.cat([A, A[:, :3]], 1)  # three duplicated columns: rank 8 of 11
    y = torch.randn(200, 1, dtype=F64, generator=g)
    M = A.T @ A
    W, factorised = gram_solve(M + 2**-40 * torch.eye(11, dtype=F64), A.T @ y)
    assert not factorised
    torch.testing.assert_close(W, torch.linalg.pinv(A) @ y)
    W, factorised = gram_solve(M + torch.eye(11, dtype=F64), A.T @ y)
    assert factorised
    torch.testing.assert_close(W, torch.linalg.solve(M + torch.eye(11, dtype=F64), A.T @ y))


@pytest.mark.parametrize("n", [1000, 200])  # primal (L < n) and dual (L > n) forms
@pytest.mark.parametrize("q,p", [(0, 40), (5, 30)])  # enhancement only; feature window + enh.
def test_incremental_update_equals_full_refit(n, q, p):
    cfg = cfg64(enhancement_nodes=300, lam=2**-10)
    net = BCN(6, cfg, torch.Generator().manual_seed(3))
    x, y = _data(n, 6)
    net.fit(x, y)
    form = net.state.form
    net.grow(q, p)
    assert net.features.width == 1 + 10 + 300 + q + p  # the intercept, v2
    assert net.state is not None and net.state.form == form
    W_full, _ = ridge(net.features(x), y, cfg.lam)
    torch.testing.assert_close(net.weight, W_full, rtol=1e-6, atol=1e-7)
    assert net.target_weight.shape == net.weight.shape


def test_block_update_chains_over_two_additions():
    cfg = cfg64(enhancement_nodes=100, lam=2**-10)
    net = BCN(4, cfg, torch.Generator().manual_seed(4))
    x, y = _data(500, 4)
    net.fit(x, y)
    net.grow(0, 50)
    net.grow(3, 20)
    W_full, _ = ridge(net.features(x), y, cfg.lam)
    torch.testing.assert_close(net.weight, W_full, rtol=1e-6, atol=1e-7)


def test_block_update_helper_matches_refit_directly():
    g = torch.Generator().manual_seed(5)
    A = torch.randn(300, 40, generator=g, dtype=F64)
    H = torch.randn(300, 7, generator=g, dtype=F64)
    Y = torch.randn(300, 1, generator=g, dtype=F64)
    for form in ("primal", "dual"):
        _, st = ridge(A, Y, 0.1, form=form)
        W, _ = ridge_add_columns(st, H)
        W_ref, _ = ridge(torch.cat([A, H], 1), Y, 0.1)
        torch.testing.assert_close(W, W_ref, rtol=1e-8, atol=1e-9)


def test_actor_gradient_flows_through_the_bcn():
    from bcda.td3 import Actor

    actor = Actor(3, 2, (32, 32), np.array([-1.0, -1.0]), np.array([1.0, 1.0]))
    critic = BCNCritic(3, 2, 1, cfg64(enhancement_nodes=50))
    obs = torch.randn(256, 3)
    act = torch.rand(256, 2) * 2 - 1
    y = (obs.sum(1) - (act ** 2).sum(1))
    critic.fit(obs, act, y, step=0)
    loss = -critic.q(obs, actor(obs), heads=1)[0].mean()
    loss.backward(inputs=list(actor.parameters()))
    grads = [p.grad for p in actor.parameters()]
    assert all(g is not None for g in grads)
    assert sum(g.abs().sum() for g in grads) > 0


def test_actor_gradient_flows_through_the_target_weights_of_the_default_rule():
    from bcda.td3 import Actor

    actor = Actor(3, 2, (32, 32), np.array([-1.0, -1.0]), np.array([1.0, 1.0]))
    critic = BCNCritic(3, 2, 1, BCNConfig())  # default: policy_weights="target"
    obs, act = torch.randn(256, 3), torch.rand(256, 2) * 2 - 1
    critic.fit(obs, act, obs.sum(1) - (act ** 2).sum(1), step=0)
    critic.soft_update(0.1)  # W_t = 0.1 W: the actor now sees a non-zero critic
    loss = -critic.q(obs, actor(obs), heads=1)[0].mean()
    loss.backward(inputs=list(actor.parameters()))
    assert sum(p.grad.abs().sum() for p in actor.parameters()) > 0


def test_dq_da_matches_finite_differences():
    net = BCN(4, cfg64(lam=2**-10), torch.Generator().manual_seed(6))
    x, y = _data(800, 4)
    net.fit(x, y)
    x0 = x[:16].clone().requires_grad_(True)
    grad = torch.autograd.grad((net.features(x0) @ net.weight).sum(), x0)[0]
    eps = 1e-6
    for j in range(4):
        e = torch.zeros(4, dtype=F64)
        e[j] = eps
        fd = ((net.features(x[:16] + e) - net.features(x[:16] - e)) @ net.weight) / (2 * eps)
        torch.testing.assert_close(grad[:, j], fd.squeeze(-1), rtol=1e-5, atol=1e-6)


def test_online_and_target_share_features():
    net = BCN(3, cfg64(enhancement_nodes=40), torch.Generator().manual_seed(7))
    x, y = _data(300, 3)
    net.fit(x, y)
    assert not torch.equal(net(x), net(x, target=True))  # target still at its initial zeros
    old_target = net.target_weight.clone()
    net.soft_update(0.005)  # Eq. (14)
    torch.testing.assert_close(net.target_weight, 0.995 * old_target + 0.005 * net.weight)
    net.soft_update(1.0)
    assert torch.equal(net(x), net(x, target=True))  # same W => same Q: same features
    net.grow(2, 10)  # growing the features grows both weight vectors
    assert net.target_weight.shape == net.weight.shape == (net.features.width, 1)
    net.soft_update(1.0)
    assert torch.equal(net(x), net(x, target=True))


def test_ensemble_q_is_the_median_of_its_members():
    critic = BCNCritic(3, 1, 2, cfg64(enhancement_nodes=30, ensemble=5, ensemble_q="median"))
    obs, act = torch.randn(100, 3), torch.rand(100, 1)
    critic.fit(obs, act, obs.sum(1) * act[:, 0], step=0)
    obs, act = torch.randn(100, 3), torch.rand(100, 1)  # off the fitted points
    x = torch.cat([obs, act], 1)
    q = critic.q(obs, act)
    for i in range(2):
        members = torch.stack([m(x) for m in critic.qf[i]])
        assert members.std(0).min() > 0  # independent random features
        torch.testing.assert_close(q[i], members.median(0).values)
        assert q.shape == (2, 100)


def test_pessimistic_pair_takes_the_minimum_for_target_and_actor_alike():
    critic = BCNCritic(3, 1, 1, cfg64(enhancement_nodes=30, ensemble=2, ensemble_q="min"))
    obs, act = torch.randn(100, 3), torch.rand(100, 1)
    critic.fit(obs, act, obs.sum(1) * act[:, 0], step=0)
    critic.soft_update(0.3)
    obs, act = torch.randn(100, 3), torch.rand(100, 1, requires_grad=True)
    x = torch.cat([obs, act], 1)
    members = torch.stack([m(x) for m in critic.qf[0]])
    assert (members[0] != members[1]).all()  # two independent BCNs
    q = critic.q(obs, act)[0]
    torch.testing.assert_close(q, members.min(0).values)
    targets = torch.stack([m(x.detach(), target=True) for m in critic.qf[0]])
    torch.testing.assert_close(critic.q_target(obs, act.detach())[0], targets.min(0).values)
    # the actor's gradient is that of whichever member is lower at each sample
    (g,) = torch.autograd.grad(q.sum(), act)
    low = members.argmin(0)
    for i in range(2):
        (gi,) = torch.autograd.grad(critic.qf[0][i](x).sum(), act)
        torch.testing.assert_close(g[low == i], gi[low == i])


def test_median_of_an_even_ensemble_is_the_mean_of_the_middle_two():
    from bcda.critics import combine

    qs = torch.tensor([[1.0, 5.0], [3.0, 2.0], [10.0, 0.0], [4.0, 4.0]])
    torch.testing.assert_close(combine(qs, "median"), torch.tensor([3.5, 3.0]))
    torch.testing.assert_close(combine(qs, "min"), torch.tensor([1.0, 0.0]))
    torch.testing.assert_close(combine(qs[:1], "median"), qs[0])


def test_dropout_only_during_fit():
    cfg = cfg64(enhancement_nodes=200, dropout=0.5)
    net = BCN(3, cfg, torch.Generator().manual_seed(8))
    x, y = _data(400, 3)
    net.fit(x, y)
    w = net.weight.squeeze()
    enh = net.features.enhancement_mask
    dropped = (w[enh] == 0).float().mean()
    assert 0.3 < dropped < 0.7  # about half the enhancement nodes were off in the fit
    assert (w[~enh] != 0).all()
    q1, q2 = net(x), net(x)
    assert torch.equal(q1, q2)  # evaluation is deterministic: no mask
    torch.testing.assert_close(q1, (net.features(x) @ net.weight).squeeze(-1).float())


def test_fixed_incremental_learning_grows_once_at_its_step():
    cfg = cfg64(fit="accumulate", enhancement_nodes=50, il="fixed", il_step=3, il_feature_nodes=5,
                    il_enhancement_nodes=20)
    critic = BCNCritic(3, 1, 1, cfg)
    obs, act = torch.randn(128, 3), torch.rand(128, 1)
    for step in range(1, 6):
        critic.fit(obs, act, obs.sum(1), step)
        assert critic.nodes == (61 if step < 3 else 86)  # with v2's intercept
    assert critic.il_events == 1


def test_accumulated_fit_is_ridge_on_the_forgotten_stack_of_batches():
    cfg = cfg64(enhancement_nodes=60, lam=1e-3, fit="accumulate", forget=0.9, solve_every=1)
    net = BCN(4, cfg, torch.Generator().manual_seed(9))
    batches = [_data(100, 4, seed=s) for s in range(3)]
    for x, y in batches:
        net.fit(x, y)
    w = [0.81, 0.9, 1.0]  # forget**age of each batch
    A = torch.cat([math.sqrt(wi) * net.features(x) for wi, (x, _) in zip(w, batches)])
    Y = torch.cat([math.sqrt(wi) * y for wi, (_, y) in zip(w, batches)])
    torch.testing.assert_close(net.weight, ridge(A, Y, 1e-3)[0], rtol=1e-7, atol=1e-8)


def test_solve_every_k_solves_the_same_statistics_every_kth_fit():
    every = {k: BCN(4, cfg64(enhancement_nodes=40, lam=1e-3, fit="accumulate", solve_every=k),
                    torch.Generator().manual_seed(3)) for k in (1, 3)}
    held = None
    for i in range(7):
        x, y = _data(64, 4, seed=20 + i)
        for net in every.values():
            net.fit(x, y)
        if i % 3 == 0:  # fits 1, 4, 7: a fresh solve of identical statistics
            torch.testing.assert_close(every[3].weight, every[1].weight, rtol=1e-9, atol=1e-10)
            held = every[3].weight.clone()
        else:  # in between, the last solve's weights are kept
            assert torch.equal(every[3].weight, held)
            assert not torch.allclose(every[1].weight, held)


def test_policy_can_read_the_target_weights():
    critic = BCNCritic(3, 1, 1, cfg64(enhancement_nodes=30, policy_weights="target"))
    obs, act = torch.randn(64, 3), torch.rand(64, 1)
    critic.fit(obs, act, obs.sum(1), step=0)
    torch.testing.assert_close(critic.q(obs, act), critic.q_target(obs, act))  # both W_t
    critic.soft_update(0.5)
    torch.testing.assert_close(critic.q(obs, act), critic.q_target(obs, act))
    # the online weights hold the fit, which the target weights follow halfway
    fitted = critic.q_online(obs, act)[0]
    assert (fitted - obs.sum(1)).pow(2).mean() < 0.5 * (critic.q(obs, act)[0]
                                                         - obs.sum(1)).pow(2).mean()


def test_float32_fast_path_matches_the_float64_reference():
    x, y = _data(600, 6)
    nets = {p: BCN(6, BCNConfig(precision=p, lam=2**-20), torch.Generator().manual_seed(10))
            for p in ("float32", "float64")}
    for net in nets.values():
        net.fit(x, y)
    q = {p: net(x) for p, net in nets.items()}
    torch.testing.assert_close(q["float32"], q["float64"], rtol=1e-3, atol=1e-3)
    grads = {}
    for p, net in nets.items():
        xa = x[:64].float().clone().requires_grad_(True)
        grads[p] = torch.autograd.grad(net(xa).sum(), xa)[0]
    rel = (grads["float32"] - grads["float64"]).norm() / grads["float64"].norm()
    assert rel < 1e-3
    assert nets["float32"].weight.dtype == F64  # the solve stays float64


def test_action_scale_stretches_only_the_action_inputs():
    cfg = cfg64(enhancement_nodes=20, action_scale=3.0)
    net = BCN(5, cfg, torch.Generator().manual_seed(4), act_dim=2)
    x = torch.randn(2000, 5, dtype=F64) * torch.tensor([1.0, 2.0, 3.0, 4.0, 5.0], dtype=F64)
    net.features.calibrate(x)
    z = (x - net.features.mean) / net.features.std
    torch.testing.assert_close(z.std(0), torch.tensor([1.0, 1.0, 1.0, 3.0, 3.0], dtype=F64),
                               rtol=1e-9, atol=1e-9)


def test_lower_gram_is_the_gram_matrix_on_and_below_the_diagonal():
    from bcda.bcn import lower_gram

    A = torch.randn(256, 605, dtype=F64)
    for blocks in (1, 3, 4):
        torch.testing.assert_close(lower_gram(A, blocks).tril(), (A.T @ A).tril(),
                                   rtol=1e-12, atol=1e-10)


def test_fused_fast_path_matches_the_reference_bcn_in_q_weights_and_gradient():
    """bcn.fused: one product for all windows and a lower-triangle Gram change the rounding
    only: after a run of accumulated fits (with the periodic solves and an IL event that
    adds a window), Q, the output weights and dQ/dx agree with the reference path."""
    x, y = _data(256, 6)
    nets = {f: BCN(6, BCNConfig(fused=f, lam=2**-20, ensemble=1), torch.Generator().manual_seed(3))
            for f in (False, True)}
    g = torch.Generator().manual_seed(5)
    for i in range(12):
        idx = torch.randint(0, 256, (128,), generator=g)
        for net in nets.values():
            net.fit(x[idx], y[idx])
            if i == 6:
                net.grow(5, 50)
    ref, fast = nets[False], nets[True]
    assert fast.features.width == ref.features.width == 656  # with v2's intercept
    assert not torch.equal(ref.gram, fast.gram)  # the fast path does take another route
    scale = ref.weight.abs().max().item()
    torch.testing.assert_close(fast.weight, ref.weight, rtol=1e-4, atol=1e-4 * scale)
    torch.testing.assert_close(fast(x), ref(x), rtol=1e-4, atol=1e-4)
    xa = {f: x[:64].float().clone().requires_grad_(True) for f in nets}
    grads = {f: torch.autograd.grad(net(xa[f]).sum(), xa[f])[0] for f, net in nets.items()}
    assert (grads[True] - grads[False]).norm() / grads[False].norm() < 1e-4


def test_the_fused_paths_q_differs_from_the_reference_as_much_as_a_second_thread_does():
    """Why bcn.fused stays out of the run key, as threads does: after one accumulated fit at
    the paper's lam, its Q-values differ from the reference path's by about what running the
    reference path on two threads instead of one changes (on the AMD EPYC 2.5e-4 and 3.1e-4
    at |Q| ~ 7: the float32 nodes' rounding, amplified by the ridge solve; on the 2.0 GHz
    Xeon of 2026-12-15 the two paths round alike here, a difference of 0)."""
    x, y = _data(2048, 6)
    idx = torch.randint(0, 2048, (256,), generator=torch.Generator().manual_seed(5))
    before = torch.get_num_threads()
    q = {}
    try:
        for name, fused, threads in (("one", False, 1), ("two", False, 2), ("fused", True, 1)):
            torch.set_num_threads(threads)
            net = BCN(6, BCNConfig(fused=fused, ensemble=1), torch.Generator().manual_seed(3))
            net.fit(x[idx], y[idx])
            q[name] = net(x).detach()
    finally:
        torch.set_num_threads(before)
    threads, fused = ((q[k] - q["one"]).abs().max().item() for k in ("two", "fused"))
    assert fused < 3 * max(threads, 2e-4) and fused < 1e-3 * q["one"].abs().max().item()


def test_the_fused_path_is_the_default_and_stays_out_of_the_run_key():
    from bcda.config import DDPGConfig, config_from_dict, with_overrides
    from bcda.runs import config_key

    plain = DDPGConfig(critic="bcn")
    assert plain.bcn.fused
    reference = with_overrides(plain, ["bcn.fused=false"])
    assert config_key(plain) == config_key(reference)
    d = plain.to_dict()
    del d["bcn"]["fused"]  # as the runs stored before the field were written: the reference path
    assert not config_from_dict(d).bcn.fused and config_key(config_from_dict(d)) == config_key(plain)
    assert config_key(plain) != config_key(with_overrides(plain, ["bcn.lam=2**-20"]))


def test_state_windows_add_a_block_of_a_that_the_action_does_not_move():
    """``bcn.state_windows``: windows of the state alone, with enhancement nodes of their own;
    the rest of A still moves with a, and the block count is what the knobs say."""
    cfg = BCNConfig(ensemble=1, state_windows=2, state_enhancement_nodes=30)
    net = BCN(6, cfg, torch.Generator().manual_seed(0), act_dim=2)
    x = torch.randn(500, 6, dtype=torch.float64)
    net.features.calibrate(x)
    moved = x.clone()
    moved[:, -2:] = torch.randn(500, 2, dtype=torch.float64)
    A, B = net.features(x), net.features(moved)
    block = 2 * cfg.feature_nodes + 30
    assert A.shape[1] == 1 + cfg.enhancement_nodes \
        + (cfg.windows + cfg.action_windows) * cfg.feature_nodes + block
    assert torch.equal(A[:, -block:], B[:, -block:])
    assert not torch.allclose(A[:, 1:-block], B[:, 1:-block])
    with pytest.raises(ValueError, match="state_enhancement_nodes"):
        BCNConfig(state_enhancement_nodes=5)


def test_recalibration_keeps_q_and_fits_a_shifted_region_better():
    """``bcn.recalibrate_every``: nodes placed on a wide calibration set, then recalibrated
    on a narrow shifted region, keep the online and target Q there (a refit), their
    restarted statistics solve to that refit, and they fit a function of the region better
    than the nodes placed on the wide set do."""
    cfg = cfg64(enhancement_nodes=200, lam=1e-6, fit="accumulate", solve_every=1,
                policy_weights="target")
    g = torch.Generator().manual_seed(4)
    wide = torch.randn(4000, 4, generator=g, dtype=F64) * 3
    narrow = 0.2 * torch.randn(3000, 4, generator=g, dtype=F64) + 1.0
    f = lambda x: torch.sin(10 * x).sum(1)  # noqa: E731 - structure at the narrow scale
    placed = {}
    for recal in (False, True):
        critic = BCNCritic(3, 1, 1, cfg)
        critic.calibrate(wide[:, :3], wide[:, 3:])
        for i in range(20):  # the statistics of a few fits on the wide set
            rows = torch.randint(0, 4000, (256,), generator=g)
            critic.fit(wide[rows, :3], wide[rows, 3:], f(wide[rows]), step=i)
            critic.soft_update(0.1)
        net = critic.qf[0][0]
        if recal:
            before = (critic.q(narrow[:, :3], narrow[:, 3:]),
                      critic.q_target(narrow[:, :3], narrow[:, 3:]),
                      net(narrow.float()).double())
            critic.recalibrate(narrow[:, :3], narrow[:, 3:])
            after = (critic.q(narrow[:, :3], narrow[:, 3:]),
                     critic.q_target(narrow[:, :3], narrow[:, 3:]), net(narrow.float()).double())
            for b, a in zip(before, after):  # each Q refitted to itself on the region
                assert float(((a - b) ** 2).mean() / b.var()) < 0.05
            M = net.gram.clone()  # lam acts on statistics of another mass: close, not equal
            M.diagonal().add_(cfg.lam)
            torch.testing.assert_close(torch.linalg.solve(M, net.rhs), net.weight,
                                       rtol=1e-3, atol=1e-4)
        A = net.features(narrow).double()
        W = ridge(A[:2000], f(narrow[:2000]), cfg.lam)[0]
        placed[recal] = float(((A[2000:] @ W).squeeze(1) - f(narrow[2000:])).pow(2).mean()
                              / f(narrow[2000:]).var())
    assert placed[True] < 0.5 * placed[False], placed


def test_recalibration_is_off_by_default_and_stays_out_of_the_run_key():
    from bcda.config import DDPGConfig, config_from_dict, with_overrides
    from bcda.runs import config_key

    plain = DDPGConfig(critic="bcn")
    assert plain.bcn.recalibrate_every == 0
    d = plain.to_dict()
    del d["bcn"]["recalibrate_every"], d["bcn"]["recalibrate_window"]  # a run stored before
    assert config_key(config_from_dict(d)) == config_key(plain)
    assert config_key(plain) != config_key(with_overrides(plain, ["bcn.recalibrate_every=5000"]))
    with pytest.raises(ValueError, match="recalibrate_every"):
        with_overrides(plain, ["bcn.recalibrate_every=-1"])


def test_v4s_action_gradient_comes_from_its_second_order_block_alone_and_fits_a_quadratic():
    """Under features='v4' the windows and enhancement nodes read the state alone: dA/da is
    zero outside the action-terms block, so the fit of Q's state part cannot bend dQ/da;
    and a Q exactly of the block's form (a state value plus a bowl whose centre is linear
    in the nodes' span) is fitted with dQ/da matching finite differences of the target."""
    cfg = with_overrides(DDPGConfig(critic="bcn"), ["bcn.features=v4", "bcn.ensemble=1",
                                                    "bcn.precision=float64"]).bcn
    assert (cfg.action_windows, cfg.action_terms) == (0, 50)
    s_dim, m = 5, 3
    net = BCN(s_dim + m, cfg, torch.Generator().manual_seed(2), act_dim=m)
    g = torch.Generator().manual_seed(3)
    s = torch.randn(4000, s_dim, generator=g, dtype=F64)
    a = 2 * torch.rand(4000, m, generator=g, dtype=F64) - 1
    x = torch.cat([s, a], 1)
    net.features.calibrate(x)
    f = net.features
    q_cols = torch.cat([torch.full((f._block_width(k, i),), k == "q") for k, i in f.order])
    assert q_cols.sum() == 50 + m * 51 + m * (m + 1) // 2
    xg = x[:64].clone().requires_grad_(True)
    A = f(xg)
    for j in torch.nonzero(~q_cols)[:40:3].flatten():  # a sample of the other columns
        dA = torch.autograd.grad(A[:, j].sum(), xg, retain_graph=True)[0]
        assert dA[:, s_dim:].abs().max() == 0
    centre = 0.5 * torch.tanh(s[:, :m])
    y = torch.sin(s).sum(1) * 10 - ((a - centre) ** 2).sum(1)
    net.fit(x, y)
    xt = x[-200:].clone().requires_grad_(True)
    dq = torch.autograd.grad(net(xt).sum(), xt)[0][:, s_dim:]
    cos = torch.nn.functional.cosine_similarity(dq.double(), -2 * (a[-200:] - centre[-200:]))
    assert cos.mean() > 0.95, cos.mean()


def test_v4_needs_its_action_terms():
    with pytest.raises(ConfigError, match="action_terms"):
        BCNConfig(features="v4", action_windows=0, action_terms=0)
    with pytest.raises(ConfigError, match="action_windows"):
        BCNConfig(features="v4", action_terms=50)
    with pytest.raises(ConfigError, match="for SAC"):
        with_overrides(SACConfig(critic="bcn"), ["bcn.features=v4",
                                                 "bcn.action_centre=target_policy"])
