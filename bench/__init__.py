"""Speed and accuracy benchmark of the environment and of its plant kernel.

``dhc-bench bench [--quick] [--json PATH]`` (:func:`.report.add_bench_arguments`) prints the
report; :func:`run_benchmark` returns it as a dict. The report is a list of sections,
:data:`SECTIONS`; each is a function ``section(ctx: BenchContext) -> Section`` that measures one
thing and returns a table (formatted rows for the report, raw numbers in ``data``). A later
measurement is one more function appended to the list; sections may share expensive
intermediate results through ``ctx.cache``. One module per section (:mod:`.env_step`,
:mod:`.kernel`, :mod:`.integrators`, :mod:`.vector_env`, :mod:`.predict`, :mod:`.ppo`, :mod:`.train`,
:mod:`.board`); the shared types and helpers in :mod:`.context`, the report in :mod:`.report`, and the PID baselines
as policies of the check simulator :mod:`dhc_env.validation` in :mod:`.policies`.

Sections
--------
1. ``env_step``: median time of one ``env.step`` of ``gym.make("DHC-Step-v0")`` and of
   ``gym.make("Pendulum-v1")`` in the same process (and of the unwrapped envs), with the spread over
   repeats of ``n`` steps, and their ratio.
2. ``kernel``: throughput of :func:`dhc_env.plant.step_batch` in cylinder-substeps per second at
   batch 1 and batch 1024 (RK4, 20 substeps).
3. ``integrators``: for each integrator option, the worst position error against Radau IIA
   (rtol 1e-10, :func:`dhc_env.validation.simulate_reference`) over closed-loop runs of the paper's tasks
   under PID-B and PID-A, and the kernel's cost per 1 ms control step at batch 1.
4. ``vector_env``: env-steps per second of the native vector env
   (``gym.make_vec("DHC-Step-v0", N, vectorization_mode="vector_entry_point")``) at N = 1, 64 and
   1024 (and 1024 on one thread), against Gymnasium's ``SyncVectorEnv`` of ``gym.make`` envs.
5. ``predict``: cost of one ``predict`` call of the PID and the adaptive controller, one
   observation and a batch of 64.
6. ``ppo``: SB3 PPO training steps per second on the vector env (:mod:`dhc_env.sb3`) against
   SB3's ``DummyVecEnv`` of single envs, same number of envs, one torch thread; total, and the
   rollout (collection) phase alone.
7. ``train``: ``dhc-bench train`` (PPO residual on PID-B, DHC-Tracking-v1) in agent steps per second
   over ``learn()``, for the v1.0 and the default recipe, each on the native vector env and on
   ``DummyVecEnv``, at the same sample budget; and the default recipe's full run, end to end.
8. ``board``: a cold ``dhc-bench leaderboard`` of the shipped entries (new process, empty
   reference-row cache), a warm one, the scoring alone, and one 10-seed entry's bootstrap against
   the per-resample loop it replaced (:mod:`.board`).

All times are wall-clock on this machine with one process; the Radau references of section 3 run
in two worker processes before that section's timings start.
"""

from dhc_bench.bench.board import bench_board
from dhc_bench.bench.context import BenchContext, Section
from dhc_bench.bench.env_step import bench_env_step
from dhc_bench.bench.integrators import bench_integrators
from dhc_bench.bench.kernel import bench_kernel
from dhc_bench.bench.ppo import bench_ppo
from dhc_bench.bench.predict import bench_predict
from dhc_bench.bench.report import SECTIONS, add_bench_arguments, print_report, run_benchmark
from dhc_bench.bench.train import bench_train
from dhc_bench.bench.vector_env import bench_vector_env

__all__ = [
    "SECTIONS",
    "BenchContext",
    "Section",
    "add_bench_arguments",
    "bench_board",
    "bench_env_step",
    "bench_integrators",
    "bench_kernel",
    "bench_ppo",
    "bench_predict",
    "bench_train",
    "bench_vector_env",
    "print_report",
    "run_benchmark",
]
