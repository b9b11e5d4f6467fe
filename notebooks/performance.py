# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.6
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Performance: what a critic update costs
#
# ```{glue:any} score_box_time_step
# :doc: scorecard.ipynb
# ```
#
# **What to look at:** the ratio of a BCDA-DDPG training step to DDPG's, per task.
#
# The paper's main claim is efficiency (Table II: BCDA-DDPG trains in 0.32-0.78 of DDPG's
# time). This page shows where a training step's CPU time goes, measured with per-phase
# thread CPU time on this project's 2-core machine (`python -m bcda bench`, one thread,
# batch 256; the variants take turns update by update, so they share the machine's noise).
#
# **How cost grows.** One ridge fit of a batch-rule BCN (the literal rule's critic update,
# node outputs included) against the number of enhancement nodes at batch 256, and against
# the batch size at 500 enhancement nodes, in the primal form $(A^\top A + \lambda I)$ and
# the dual form $(A A^\top + \lambda I)$; the filled marker is the form the BCN picks
# ($L \le N$: primal). For comparison, one Adam step of an MLP critic against its width
# (two hidden layers). Rerun: `python -m bcda bench --task HCH --scaling
# data/bench/scaling_HCH.csv`.

# %% tags=["parameters", "remove-cell"]
data_dir = None  # results directory with a bench/ folder; None: bcda.results.DATA
out_dir = None  # PNG, SVG and CSV go here; None: <repo>/_build/artefacts/performance
scaling_file = "scaling_HCH.csv"  # the scaling curves in <data_dir>/bench/
steps_file = "steps_7tasks.csv"  # the per-task training-step costs in <data_dir>/bench/
sb3_file = "sb3.csv"  # ours against Stable-Baselines3 in <data_dir>/bench/
sb3_full_file = "sb3_full.csv"  # SB3's curves at the protocol's length in <data_dir>/bench/
options_file = "options_HCH.csv"  # the opt-in fast paths in <data_dir>/bench/
allocator_file = "allocator.csv"  # glibc's malloc, default against keeping freed memory
fused_file = "bcn_fused.csv"  # the broad critic's fused path (the default) against the reference

# %% tags=["hide-input"]
import warnings

warnings.filterwarnings("ignore", message="IProgress not found")  # tqdm without ipywidgets

import matplotlib.pyplot as plt
from myst_nb import glue

from bcda import bench, nbparams, plots

out = nbparams.out_path(out_dir, "performance")
path, scaling = nbparams.read_bench(data_dir, scaling_file, "scaling")
print(f"read {nbparams.shown(path)}: {len(scaling)} timings")

# %% tags=["hide-input"]
fig = plots.scaling_figure(scaling)
plots.save_figure(fig, out, "performance_scaling")
plt.show()

# %% [markdown]
# ## The timings
#
# Filled markers above are the rows with `auto` true.

# %% tags=["nbval-check-output", "hide-input"]
table = bench.scaling_table(scaling)
plots.save_table(table, out, "performance_scaling")
table

# %% tags=["nbval-check-output", "hide-input"]
from IPython.display import Markdown

facts = bench.scaling_facts(scaling)
Markdown(
    f"The BCN's automatic choice of form is the faster one in {facts['agree']} of "
    f"{facts['settings']} settings "
    "(it can miss only near $L = N$, where the two cost about the same). At the paper's size "
    f"(500 enhancement nodes, batch 256) a literal ridge fit costs {facts['literal_ms']:.2f} ms "
    f"against {facts['mlp_ms']:.2f} ms for a 256-256 MLP critic's Adam step. The `default` rule's update is "
    "not on this page's curves: it adds each batch's $L \\times L$ Gram matrix to its "
    "statistics (a cost that grows with $L^2 N$) and factorises the $L \\times L$ matrix "
    "every fourth fit ($L^3/3$), so its cost is that of the primal form at any batch size.")

# %% [markdown]
# ## A training step on each task: BCDA-DDPG against DDPG (Table II's ratio)
#
# One training step is one MuJoCo `env.step` plus one update (critic, actor, target; DDPG
# updates the actor on every step). Each variant's update is timed on synthetic transitions
# of the task's sizes, the variants taking turns update by update; the env step is
# timed on the real task with random actions. Evaluation and the loop's bookkeeping are
# left out: they cost the same for every critic. `load` is the machine's 1-minute load
# average when the benchmark started: on a loaded machine the milliseconds are inflated, the
# ratios (interleaved variants) much less. The paper's ratio is Table II's
# BCDA-DDPG / DDPG training time (TensorFlow on a Tesla T4). Rerun: `python -m bcda bench
# --steps data/bench/steps_7tasks.csv --reps 100`.
#
# **On a GPU.** `--device cuda` runs the networks, the replay minibatches and the broad
# critic's fit on the GPU; the ridge solve stays in float64 there. Its cost is the Gram
# product of each fit ($256 \times 701^2$ multiply-adds for one BCN) and a Cholesky
# factorisation every fourth fit. A T4 runs float64 at 1/32 of its float32 rate (about
# 0.25 against 8 TFLOP/s): its fit runs a few times faster than on one CPU core, while the
# MLP's float32 products run 32 times faster again, so the BCN's relative cost rises there.
# Data-centre GPUs (A100, H100) run float64 at half their float32 rate.
# `scripts/gpu_bench.sh` measures it (pending: no GPU machine yet).

# %% tags=["hide-input"]
path, steps = nbparams.read_bench(data_dir, steps_file, "steps")
print(f"read {nbparams.shown(path)}: {steps['task'].nunique()} tasks x "
      f"{steps['variant'].nunique()} variants, broad critic {bench.constructions(steps)}")
glue("perf_steps_critic", bench.constructions(steps), display=False)
fig = plots.step_phases_figure(steps)
plots.save_figure(fig, out, "performance_steps")
plt.show()

# %% tags=["nbval-check-output", "hide-input"]
ratio = bench.step_ratios(steps).round(3)
plots.save_table(ratio, out, "performance_step_ratios")
ratio

# %% tags=["nbval-check-output", "hide-input"]
ranges = bench.ratio_ranges(ratio)
for tag in ("literal", "default", "one"):  # quoted on other pages
    glue(f"perf_ratio_{tag}_min", ranges[tag][0], display=False)
    glue(f"perf_ratio_{tag}_max", ranges[tag][1], display=False)
lit, dft, one, paper_ratio = (ranges[k] for k in ("literal", "default", "one", "paper"))
Markdown(
    f"**Table II's ratio does not hold on a CPU.** No variant reaches the paper's ratio on "
    f"any task ({int(ratio['meets paper'].sum())} of {len(ratio)} cells). The literal rule's "
    f"step costs {lit[0]:.2f}-{lit[1]:.2f} of DDPG's: its ridge fit "
    "costs about an MLP critic's Adam step, and the actor's update (the same deep actor, "
    "back-propagated through the BCN instead of the MLP) costs the same. One BCN of the "
    f"default rule costs {one[0]:.2f}-{one[1]:.2f}: each fit adds a "
    f"${bench.bcn_width(steps)} \\times {bench.bcn_width(steps)}$ float64 Gram matrix to its "
    "statistics. BCDA-DDPG's default critic, "
    f"a pair of such BCNs, costs {dft[0]:.2f}-{dft[1]:.2f}. The paper's ratios "
    f"({paper_ratio[0]:.2f}-{paper_ratio[1]:.2f}) would need the critic update to be nearly free "
    "*and* the actor update to be cheaper than DDPG's; neither holds here.")

# %% [markdown]
# ### Headroom and MuJoCo's own rate
#
# `arith_frac` is the share of an update's profiled CPU time in dense products and the
# ridge's factorisations (`torch.profiler`); `headroom` is the share of a whole training
# step outside the env and that arithmetic, an estimate of what removing Python and
# small-tensor overhead could still save. `mujoco_steps_per_s` is the env alone.

# %% tags=["nbval-check-output", "hide-input"]
head = bench.headroom_table(steps)
plots.save_table(head, out, "performance_headroom")
head

# %% [markdown]
# ## Ours against Stable-Baselines3
#
# SB3 2.9.2's DDPG, TD3 and SAC against ours with matched settings (256-256 networks,
# batch 256, learning rate 3e-4, 5000 random steps, the same seeds and evaluation envs),
# one torch thread each, training steps per second of thread CPU time (evaluation
# excluded). Rerun: `python -m bcda bench --sb3 data/bench/sb3.csv --sb3-steps 10000
# --sb3-fast` (`--sb3-fast` adds ours with the opt-in fast paths, in the same run).

# %% tags=["nbval-check-output", "hide-input"]
from bcda import sb3bench

path, sb3_runs = nbparams.read_bench(data_dir, sb3_file, "sb3")
sb3 = sb3bench.summary(sb3_runs)
plots.save_table(sb3, out, "performance_sb3")
print(f"read {nbparams.shown(path)}: {int(sb3_runs['steps'].iloc[0]):,} steps per run, "
      f"{sb3_runs['seed'].nunique()} seed(s)")
sb3.set_index(["task", "algo"])[["bcda steps/s", "sb3 steps/s", "speed-up", "target",
                                  "meets target", "fast speed-up"]]

# %% tags=["nbval-check-output", "hide-input"]
n_steps = int(sb3_runs["steps"].iloc[0])
glue("perf_sb3_speedup_min", float(sb3["speed-up"].min()), display=False)
glue("perf_sb3_speedup_max", float(sb3["speed-up"].max()), display=False)
fast = "fast speed-up" in sb3  # bench --sb3-fast: ours with bfloat16 and fused Adam as well
for end, f in (("min", min), ("max", max)):
    glue(f"perf_sb3_fast_speedup_{end}", float(f(sb3["fast speed-up"])) if fast else float("nan"),
         display=False)
fast_text = (f" With the opt-in fast paths (`precision=bfloat16`, `fused_adam=true`, timed in "
             f"the same benchmark run) ours runs at {sb3['fast speed-up'].min():.2f}-"
             f"{sb3['fast speed-up'].max():.2f}x, and {int(sb3['fast meets target'].sum())} of "
             f"{len(sb3)} cells reach the target." if fast else "")
Markdown(
    f"**Throughput target not met.** Ours runs at {sb3['speed-up'].min():.2f}-"
    f"{sb3['speed-up'].max():.2f}x SB3's steps per second ({int(sb3['meets target'].sum())} "
    f"of {len(sb3)} cells reach the target of 2x for DDPG and TD3, 1.5x for SAC).{fast_text} "
    "Both spend most of a training step in the same 256-256 matrix products, which no "
    "amount of Python trimming removes; the opt-in fast paths below cut the update by about "
    "a fifth. The returns compare runs of "
    f"{n_steps:,} steps ({n_steps - 5000:,} of them learning) on "
    f"{sb3_runs['seed'].nunique()} seed(s): they show both sides train, not that they "
    "reach the same return; the next section compares returns at the protocol's length.")

# %% [markdown]
# ### Returns at the protocol's length
#
# SB3's DDPG trained for the protocol's 100,000 steps, its deterministic policy evaluated
# every 5,000 steps exactly as ours is (the same 5 evaluation envs, seeded `seed + 10000`),
# against our stored Fig. 3 DDPG runs (evaluated every 500 steps; the table uses the steps
# both evaluate at). `final` is the evaluation at 100,000 steps; `late` is the mean over
# the 10 evaluations at 55,000-100,000 steps, less noisy. `late diff / sd` is the
# difference of the means over the root-mean-square of the two seed standard deviations;
# the returns are "equal within the seed spread" when its magnitude is at most 1
# (`bcda.sb3bench.full_length_table`). Rerun: `python -m bcda bench --sb3-full
# data/bench/sb3_full.csv --sb3-tasks INP --sb3-seeds 3` (about 14 CPU minutes per seed
# on INP; cells already in the file are kept).

# %% tags=["nbval-check-output", "hide-input"]
path, sb3_full = nbparams.read_bench(data_dir, sb3_full_file, "sb3-full")
full_tasks = list(dict.fromkeys(sb3_full["task"]))
full_algos = list(dict.fromkeys(sb3_full["algo"]))
full_steps = int(sb3_full["steps"].max())
ours_full = sb3bench.stored_curves(nbparams.data_path(data_dir), full_tasks, full_algos,
                                   full_steps)
full = sb3bench.full_length_table(sb3_full, ours_full)
plots.save_table(full, out, "performance_sb3_full")
print(f"read {nbparams.shown(path)}: {len(sb3_full.groupby(['task', 'algo', 'seed']))} SB3 "
      f"runs of {full_steps:,} steps")
full.set_index(["task", "algo"])[["ours late", "ours late sd", "sb3 late", "sb3 late sd",
                                   "late diff / sd", "within seed spread"]]

# %% tags=["hide-input"]
fig = plots.sb3_full_figure(full, ours_full, sb3_full)
plots.save_figure(fig, out, "performance_sb3_full")
plt.show()

# %% tags=["nbval-check-output", "hide-input"]
for _, row in full.iterrows():
    glue(f"perf_sb3_full_{row['algo']}_{row['task']}_ratio", float(row["late diff / sd"]),
         display=False)
    glue(f"perf_sb3_full_{row['algo']}_{row['task']}_verdict",  # a word, for the status page
         "equal within the seed spread" if row["within seed spread"] else
         "not equal within the seed spread", display=False)
Markdown(" ".join(
    f"**{r['algo'].upper()} on {r['task']}: "
    f"{'equal within the seed spread' if r['within seed spread'] else 'not equal'}.** "
    f"Late return: ours {r['ours late']:.0f} (sd {r['ours late sd']:.0f}, "
    f"{int(r['ours seeds'])} seeds), SB3 {r['sb3 late']:.0f} (sd {r['sb3 late sd']:.0f}, "
    f"{int(r['sb3 seeds'])} seeds); the difference is {abs(r['late diff / sd']):.2f} seed "
    "standard deviations."
    for _, r in full.iterrows()))

# %% [markdown]
# ### The opt-in fast paths
#
# `fused_adam=true` uses Adam's fused kernel (the same update, rounded differently);
# `precision=bfloat16` runs the DNNs' matrix products under CPU bfloat16 autocast with
# float32 weights, gradients and Adam state (a test checks Q-values and actor gradients
# against the float32 path). Neither touches the BCN or its float64 ridge solve. Neither is
# the default: bfloat16's returns are not yet shown equal to float32's, and fused Adam would
# change the committed runs' numbers in the last digits. Per-update thread CPU time at
# HalfCheetah's sizes, interleaved. Rerun: `python -m bcda bench --task HCH --options
# data/bench/options_HCH.csv --reps 200`.

# %% tags=["nbval-check-output", "hide-input"]
path, options = nbparams.read_bench(data_dir, options_file, "options")
print(f"read {nbparams.shown(path)}")
opt = bench.options_table(options)
plots.save_table(opt, out, "performance_options")
opt

# %% [markdown]
# **The broad critic's fused path** (`bcn.fused`, the default since 2026-12-13) computes all ten feature
# windows of Eq. (3) in one matrix product instead of ten, and of the Gram matrix
# $A^\top A$ of the accumulated ridge statistics only the block rows on and below the
# diagonal (the Cholesky factorisation reads nothing else): 5/8 of the arithmetic. The maths
# is the same, rounded differently. A test runs a reference BCN and a fused one through
# accumulated fits, periodic solves and an incremental-learning event, and checks that
# they agree: Q, output weights and $\partial Q / \partial x$ within $10^{-4}$. After one fit
# its Q-values differ from the reference path's by about what running the reference path
# on two threads instead of one changes (a test checks that too), so, like `threads`, it
# stays out of the run key: the broad-critic runs stored before it, on the reference path,
# stand for their runs, and Table II and the provenance page name the path (`bcn_path`)
# behind each number. Per-update thread CPU of BCDA-DDPG's default pair, interleaved. Rerun:
# `python -m bcda bench --fused data/bench/bcn_fused.csv --reps 100`.

# %% tags=["nbval-check-output", "hide-input"]
path, fused = nbparams.read_bench(data_dir, fused_file, "fused")
print(f"read {nbparams.shown(path)}")
fused_table = bench.fused_table(fused)
plots.save_table(fused_table, out, "performance_fused")
glue("perf_fused_min", float(fused_table["speed-up"].min()), display=False)
glue("perf_fused_max", float(fused_table["speed-up"].max()), display=False)
fused_table

# %% [markdown]
# ### Page faults: keeping freed memory
#
# A broad-critic update allocates and frees float64 blocks of 1-3 MB several times per step:
# the Gram matrix $A^\top A$, its copy for the solve, the Cholesky factor. With glibc's
# default settings each such block is a fresh `mmap` (or the heap is trimmed between
# steps), and every page of it faults on first touch. Since 2026-12-13 every run and
# benchmark calls `bcda.utils.keep_freed_memory`, which raises malloc's mmap and trim
# thresholds so the blocks are reused from the heap. Only where memory comes from changes,
# never a number: a test trains the same run both ways and compares the returns bit for
# bit. Each run records the setting (`timing["allocator"]`); runs stored before it ran
# under the default. Below, DDPG and BCDA-DDPG updates in fresh processes, alternating
# the two settings over 3 rounds (the setting is process-wide, so it cannot be interleaved
# update by update); medians over rounds. Rerun: `python -m bcda bench --allocator
# data/bench/allocator.csv --reps 100`.

# %% tags=["nbval-check-output", "hide-input"]
path, alloc = nbparams.read_bench(data_dir, allocator_file, "allocator")
print(f"read {nbparams.shown(path)}: {alloc['round'].nunique()} rounds")
alloc_table = bench.allocator_summary(alloc).set_index(["task", "variant"]).round(2)
plots.save_table(alloc_table, out, "performance_allocator")
bcn_rows = alloc_table.xs("BCDA-DDPG (default)", level="variant")
glue("perf_alloc_faults_min", float(bcn_rows["default faults"].min()), display=False)
glue("perf_alloc_sys_max", float(bcn_rows["default sys ms"].max()), display=False)
alloc_table

# %% tags=["nbval-check-output", "hide-input"]
share = 100 * bcn_rows["default sys ms"] / bcn_rows["default ms"]
Markdown(
    f"**Keeping freed memory removes the broad critic's page faults**: "
    f"{bcn_rows['default faults'].min():.0f}-{bcn_rows['default faults'].max():.0f} per "
    f"BCDA-DDPG update with the default malloc, {bcn_rows['kept faults'].max():.0f} or fewer "
    f"with it. With them go {bcn_rows['default sys ms'].min():.1f}-"
    f"{bcn_rows['default sys ms'].max():.1f} ms of system time per update. The MLP "
    "critic's update hardly faults either way, so its cost does not change. The speed-up "
    f"column is {bcn_rows['speed-up'].min():.2f}-{bcn_rows['speed-up'].max():.2f} for the "
    "broad critic. It is noisy because this A/B ran while two training runs shared the "
    f"machine's two cores. The saved system time is the robust part: {share.min():.0f}-"
    f"{share.max():.0f} % of a default update.")

# %% [markdown]
# ## The whole protocol: projected cost
#
# Every distinct run of the paper's specs (150 runs of 100,000 steps), priced at its
# stored thread CPU time where the run is in `data/`, else at the median cost per step of
# stored runs of the same algorithm, critic and task (`bcda.costs.protocol_cost`, the
# dry run's estimate). Broad-critic runs are priced from the rules study's 50k runs where
# no protocol run exists yet, their critic phase rescaled to the run's number of BCNs (the
# default pair, Fig. 7's five). A task with no stored broad-critic run of the algorithm
# (and construction) is priced at the algorithm's broad-critic cost on the other tasks, plus
# what this task's MLP runs spend outside their updates (env, evaluation) minus what the
# other task's do (`bcda.costs.measured_shift`), else at its MLP cost times the benchmark's
# BCN/MLP per-step ratio for that task (the table above, `data/bench/steps_7tasks.csv`). Runs are priced
# for the CPU model that timed the most stored runs (`bcda.costs.reference_cpu`), so
# the projection depends on `data/` and not on the machine that builds the book. The wall
# time assumes 2 workers kept busy on a 2-core machine.

# %% tags=["nbval-check-output", "hide-input"]
from bcda import costs

per_spec, total = costs.protocol_summary(nbparams.data_path(data_dir))
plots.save_table(per_spec, out, "performance_protocol")
per_spec

# %% tags=["nbval-check-output", "hide-input"]
for key, value in total.items():
    glue(f"perf_protocol_{key}", value, display=False)  # the reproduce and status pages
Markdown(
    f"**The whole protocol is projected at {total['cpu_h']:.0f} CPU hours, about "
    f"{total['wall_h']:.0f} hours of wall time with 2 workers**, against our "
    f"target of under 8 hours: not met. The {total['bcn_runs']:.0f} "
    f"broad-critic runs take {total['bcn_h']:.0f} of those CPU hours and the "
    f"{total['mlp_runs']:.0f} MLP runs {total['mlp_h']:.0f}: a BCN "
    "step costs more than an MLP step (the table above), mostly the default rule's float64 "
    "Gram updates, two per step for the default pair. The projection prices broad-critic runs "
    "on the fused path, the default since 2026-12-13: a run stored on the reference path is "
    "rescaled by the fused benchmark's speed-up until fused runs of its shape are stored "
    "(`bcda.costs.fused_speedup`). The opt-in fast paths above would cut the MLP updates "
    "by about a fifth.")
