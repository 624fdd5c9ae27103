"""Batch-sweep benchmark (issue 3): wobblejax batches against a numba kernel, scipy and naive diffrax.

    python benchmarks/bench_sweep.py            # writes benchmarks/results_sweep.md
    python benchmarks/bench_sweep.py --quick    # smaller sizes, for a smoke test

The work: full 0.25 s hard-shoe simulations (Table 1 body) at N touchdown velocities from 0.2 to
1.2 m/s, with impact and active peaks. Every timing is warm (compiled before the clock starts) and
taken in this one run, so the ratios compare like with like on this machine. Needs the ``bench``
extra (numba, scipy).
"""

from __future__ import annotations

import os

# One XLA CPU device per core, so that wobblejax can shard the batch over all cores (as over GPUs).
# Must be set before jax is imported.
os.environ.setdefault("XLA_FLAGS", f"--xla_force_host_platform_device_count={os.cpu_count()}")

import argparse  # noqa: E402
import datetime  # noqa: E402
import platform  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

jax.config.update("jax_enable_x64", True)

import wobblejax as wj  # noqa: E402
from wobblejax import _sweep  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests"))  # the independent scipy model (tests/reference.py)

import _numba_kernel as nk  # noqa: E402
import reference as ref  # noqa: E402
from _machine import cpu_name  # noqa: E402

NOTES = """## What each step bought

Not rerun by this script (each configuration is a compile of minutes on this machine); the figures of the
runs that measured them, each a ratio within one run.

| step | measured | bought |
|---|---|---:|
| naive: one vmap, dense 0.1 ms SaveAt, metrics in a second jit, one device | 2026-12-15, 4096 members: 1,266 simulations/s | |
| chunks of 1024 (padded, one compile), metrics in the same jit | same run: 2,242 | 1.77x |
| coarser save grid (1301 samples instead of 2501) | same run: 3,410 | 1.52x |
| save at the solver's own steps, features polished, rtol 1e-6 (note 14) | same run: 13,844 | 4.06x |
| batch axis sharded over 2 CPU devices (the replaced path) | same run: 20,445 | 1.48x |
| the fused batch integrator, note 15 (one while-loop a device, features tracked, `_metrics_one` on a record) | 2026-12-16, 8,192 members, load 3.5-7.4: 4,082 against the replaced path's 3,641 | 1.12x |
| features as bracketing steps, refinement on 2-3 rows, no sort (note 16) | 2026-12-16, 2,048 members, load 6-12: 3,563 against 3,240 | 1.10x |
| loop and refinement as two programs (note 16) | 2026-12-16, 8,192 members, load 7-10: 2,716 against 2,482 | 1.09x |
| the maxima's searches as Newton on their steps, the take-off's bisection only where there is one (note 20) | 2026-12-17, 10,000 members, quiet machine (load ~1.5), best of 3, two A/B rounds: 13,330 and 15,074 against 8,886 and 10,275 | 1.47-1.50x |
| the brackets of the features updated under `lax.cond`, chunks launched before the last is read, the package's own log in the loop's contact law and controller (note 22) | 2026-12-20, 10,000 members, `benchmarks/ab_revisions.py 4d305d0 cc91180 24ecd09`, 2 devices, best of 9 interleaved: cc91180 73,489 against 24ecd09's 46,251 | 1.59x |
| the maxima's trial steps batched along the last axis, the record of the rise written only while a member rises (note 22) | same run: 4d305d0 77,246 against 73,489 | 1.05x |

## What was tried, and what it bought

Measured during development on this machine (2 shared cores, noisy: +-30% between runs), 256 members:

1. **Where the time goes.** A vmapped Tsit5 solve of 0.25 s takes ~110 steps and, saving only the final
   state, runs at ~9,000-18,000 simulations/s on one core. Saving at 2501 times (diffrax `SaveAt(ts=...)`)
   cuts that 4-6x: every saved time is an iteration of an inner while-loop that evaluates the solver's dense
   interpolant, and under `vmap` that loop runs in lockstep. Dense saving, not the solve, is the cost.
2. **Metrics in the same jit, chunks of 256 per device, padded** (one compile per chunk shape, for every
   batch size): 1.5x over the naive single vmap in a quieter run, 0.86x in a run with the load average at 5
   (other work on the 2 cores): within the noise here. Its sure gains are memory (the naive vmap of 10,000
   holds 10,000 x 2501 x 8 states, 1.6 GB) and persistence/resume per chunk. 64 per device is clearly too small.
3. **Metrics: higher derivatives only where they are used.** The metrics need F and dF/dt at every sample
   (to detect features) but d2F/dt2 and d3F/dt3 only at the few samples bracketing a peak, band edge or
   take-off; computing them only there made `wj.metrics` 2.3x faster (352 -> 156 ms for 256 x 2501
   samples), with identical results (0 difference on 14 runs) and gradients.
4. **Batch save grid** (0.1 ms in the 50 ms impact window, 0.25 ms after: 1301 samples): 1.3x. Coarser
   grids were tried and rejected for accuracy, not speed: 0.5 ms everywhere misses the 20% loading-band
   crossing near the x^d touchdown singularity, and where e != 1 the |v|^e kink at v1 = 0 near the impact
   peak cost up to 4e-5 in the impact peak; after 50 ms, 0.5 ms moved flat active-peak times by 15 us.
5. **Sharding over the 2 CPU cores** (`XLA_FLAGS=--xla_force_host_platform_device_count=2`): 1.2-1.9x,
   limited by the other work sharing the cores.
6. **Not adopted**: Dopri5 instead of Tsit5 (its dense output is ~2.6x cheaper to save, but it needs rtol
   5e-8 to keep peaks within 1e-5 of DOP853, and end to end it gained only 10-20%, within the noise);
   `ForwardMode`/`DirectAdjoint` instead of the checkpointed adjoint's loops (no measurable change).
7. **Also fixed on the way**: `max_loading_rate` depended on the save step by up to 9% (the band edge was a
   sample); the band edges are now located on the interpolant, so it is save-step independent (1e-7).

8. **Samples at the solver's own steps** (`SaveAt(t0=True, steps=True)`, the batch default since then): the
   metrics refine peaks on a quintic Hermite interpolant built from the exact time derivatives of the GRF at
   each sample, which is 6th order and so more accurate than the Tsit5 step that produced the samples; the
   solver's ~110-160 steps replace the 1301 interpolated samples. 2.3x over the coarse grid, with peaks still
   within 1e-5 of DOP853 (`tests/test_sweep.py`); members needing more steps than the buffer are flagged
   with status 2, never silently truncated. Chunks of 512 per device were the best of 256-4096.

Then, profiling one compiled chunk (512 members, one device, per member): solve 118 us, metrics 33 us,
131 us in all. A vmapped diffrax Tsit5 solve with constant parameters saving only the end state took 63 us,
a hand-written Dormand-Prince loop in plain JAX (same model, same tolerance) 43 us, and the numba kernel 43 us
per member on one core at rtol 1e-6: XLA's batched arithmetic is not the limit; overheads are.

9. **The contact law as `exp(p log x)` with shared logarithms** (`_contact.py`): `x^b`, `x^d` and `|v|^e`
   were three `pow` calls per evaluation; `pow` costs ~11 ns per float64 on this CPU, one log and two exps
   together ~4.5 ns, and the derivatives (`p x^p / x`) reuse the exponentials. The solve went 118 -> 77 us per
   member, the metrics 33 -> 20 us (chunk 131 -> 100 us); and the metrics reuse the run's GRF instead of
   recomputing it (chunk 100 -> 92 us). Results: the same to rounding; forward- and reverse-mode derivatives
   now agree to ~1e-8 instead of 1e-14 (they accumulate in different orders), far inside the 1e-5 checks.
10. **Unrolled Runge-Kutta stages** (`_solver.py`): diffrax's generic Runge-Kutta step runs the 7 stages as an
   inner `while_loop` (it serves implicit and SDE methods too); the same Tsit5 tableau written as straight-line
   code inside diffrax's own loop, controller and saving: solve 69 -> 42 us per member (chunk 92 -> 66 us),
   same step counts, same solution to within the tolerance (`tests/test_solver.py`).
11. **A tighter step buffer**: the metrics read every buffer row, used or not; 256 rows per 0.25 s instead of
   512: chunk 66 -> 57 us per member. A member needing more steps is rerun at simulate's own limit (20,000
   steps) instead of failing, so it costs one more (small) compile only when it happens.

12. **Tried, not adopted: Dopri8** (8th order, 13 stages) with the same unrolled step: 41 steps instead of 111
   at rtol 1e-7, chunk 57 -> 46 us per member. Rejected for accuracy: against the batch path at rtol 1e-12
   (64 members, v0 0.2-1.2), Dopri8 at rtol 1e-7 misses the impact peak by up to 7.5e-6, its time by 6.7e-5 and
   the maximum loading rate by 6.2e-5, where Tsit5 at the same rtol misses by 2.5e-6, 2.9e-6 and 2.2e-5: with
   2.7x fewer samples the peak refinement between samples, and the x^d touchdown singularity, cost more than
   the higher order gains. Its speed would come from skipping accuracy.
13. **Where the time of a chunk goes, per kernel** (XLA's own trace, `--xla_cpu_enable_xprof_traceme`, one
   device, 512 members, ~36 ms a chunk): the solver's while-loop is 27-32 ms of it, the metrics and padding
   after it ~5 ms. Per loop iteration (139 for the chunk's slowest member; 111 accepted steps on average): the
   6 vector-field evaluations 40-50% of the loop, the predicated write of the step buffer (read of the old row,
   then a scatter: each member's row is at its own index) ~15-20%, the error norm ~10%, the stage sums ~12%,
   the rest selects of the lockstep loop. float64 `log` costs ~4 ns against ~1 ns for `exp` here, so the
   contact law's two logs are about a third of a vector-field evaluation. Tried on that basis, no gain beyond
   the noise: an error norm written as a sum of the 8 squares instead of diffrax's reduction (65-78 us against
   70-72 us per member, the same steps), XLA without its YNNPACK reduction fusion, wider vectors
   (`--xla_cpu_prefer_vector_width=512`), single-threaded Eigen, 4 or 8 CPU devices instead of 2.
   **Adopted: 1024 members per device** (was 512): 23,700 and 22,800 against 17,500-20,500 simulations/s for
   10,000 touchdown velocities, and 24,400-24,600 against 17,200-20,900 for 8,192 random bodies (k1, k2, c1,
   c2, m1, k3 within 30% of Table 1; 115 mean and 138 max steps); 2048 was slower. A step costs ~30 kernels,
   each with a fixed dispatch, which a larger chunk amortizes.
   **Thread use**: by the per-thread CPU time of the process, one device keeps XLA's two worker threads ~55%
   busy each, two devices ~60-70% each: the kernels of one loop iteration are dispatched one after the other,
   so both devices' loops share two threads that wait on each other's dispatches. Two separate processes of one
   device each ran ~1.25x the throughput of one process with two devices.

14. **Accuracy first: a 1 us first step, features polished on the solution, then rtol 1e-6 at the steps**
   (2026-12-15; `INITIAL_STEP` in `_simulate.py`, `polish_feature` in `_metrics.py`, `BATCH_RTOL` in `_sweep.py`).
   Against the batch path at rtol 1e-12 on 64 random members (Table 1 and the shoe's a, c within 30%, b 1.3-1.6,
   d 0.65-0.85, e 0.9-1.15, v0 0.2-1.2), the old batch default (rtol 1e-7, at the steps) missed impact peaks by
   up to 5.5e-6, the average loading rate by 2.5e-5 and the maximum loading rate by 9.4e-5, in 142 mean steps.
   Two causes, neither of them the integrator's order: (a) **the start**: diffrax's initial-step heuristic sees
   F = 0 at touchdown and took a first step of 0.2-1.6 ms across the x^d singularity, where the error estimate
   understates the error (impact peak 2e-5 off at rtol 1e-6 on 8 members against scipy DOP853, 3e-7 with a first
   step of 1 us, which costs ~3 steps; every solve now starts so); (b) **between far-apart samples**: at rtol 1e-6
   the steps near a flat 414 N impact peak were 1.3 ms apart and the quintic Hermite interpolant of F missed the
   peak by 1.7e-4, while the same solution sampled every 0.1 ms was within 7e-7. At the solver's steps the
   metrics now find each feature on the interpolant and then polish it by Newton on the Taylor series of F at
   the state one Tsit5 step from the sample (exact F and its derivatives there), and they also find a maximum
   loading rate inside the band in an interval that holds a minimum of dF/dt too (`tests/test_sweep.py`).
   With both, rtol 1e-6 keeps every metric of the 64 members within 1e-5 of the rtol-1e-12 run (impact peak
   2.5e-7, active peak 4.8e-8, their times 0.2 us, loading rate 6.8e-6, maximum loading rate 9.5e-6), better
   than the old default on all but the active peak (1.2e-8 then), in 96 mean steps instead of 142 (82 instead
   of 121 for this benchmark's members). **Adopted: rtol 1e-6 for batches at the solver's steps** (`BATCH_RTOL`,
   the compiled kernel's tolerance; ~23,000 -> ~28,000 simulations/s in one session, less than the ratio of the
   steps since the polish and the fixed costs remain). `simulate` keeps rtol 1e-7 and no polish: its 0.1 ms
   samples come from the dense output, and at rtol 1e-6 they put the loading rate 2.4e-5 and an active-peak time
   5.5 us off (1e-7: 4e-6 and 0.09 us; impact peak 9e-8), while the polish there would make gradients through
   the metrics compile 1.6x longer (one gradient of the impact peak: 33 -> 54 s). Also measured, not adopted: a
   vectorizable float64 log written in `jnp` (frexp and an atanh series, 2 ulp) costs 1.5 ns against XLA's
   4.0 ns, which for the 12 logs of a step would save ~30 ns of the ~400 ns a member's step costs: under the
   noise here.

15. **The batch integrator** (issue 11, 2026-12-16; `wobblejax/_batch.py`, the default of `simulate_batch`,
   `sweep` and `evaluate_batch`/`sobol`): one `lax.while_loop` per device (`shard_map`, no collective in the
   loop condition) over a struct of arrays (the state an `(8, B)` array, t and the step end `(B,)`), calling
   the package's own Tsit5 step (`_solver.Tsit5`, on `(8, B)`), vector field and contact law, diffrax's
   PIDController rule (I controller, its defaults, 100-ulp clip at t1) and error norm written out; the
   features tracked in the carry (impact/minimum flags, the running active maximum with the samples around
   it, the take-off interval) and refined once after the loop with `_metrics`' `refine_max`,
   `_polish_maxima` and `_metrics_one` itself on a record of the rise (touchdown plus one row per loop
   iteration, 64 rows, a `dynamic_update_slice` at the shared iteration index; members whose rise outgrows
   it are rerun with 4x the rows). Same metrics as the replaced path to 6e-15 (impact peak), 6e-11 (active
   peak), 3e-9 s (active time) on note 14's 64 random members, mean steps 95.9 against 96.0. Measured in one run
   (`python benchmarks/ab_batch.py 8192`, 8,192 touchdown velocities, 2 CPU devices, best of 3, load
   average 3.5 at the start and 7.4 at the end: the machine was shared with three other sessions, so the
   absolute figures are ~5-8x below the quiet ones above, and only the ratios compare): fused 4,082
   simulations/s, the replaced vmapped diffrax path (`_sweep._chunk` at the steps, step buffer) 3,641, the
   numba kernel 5,406: **1.12x the replaced path and 0.76x numba, so the issue's goals (3x, 1.5x) are not
   met.** Where it goes, from ablations in one process each (8,192 members, load 4-9): the bare loop
   (features and record removed by XLA's dead-code elimination) 15,400-16,000 simulations/s; with the
   in-loop feature tracking but no record 7,000; with the record 4,700; with the refinement after the loop
   4,000 (same load class). So the integrator alone is ~4x the replaced path, and the tracking (about 60
   `where`s of `(B,)` arrays an iteration, the jvp of F at each new sample) and the post-loop refinement
   (a `_metrics_one` on 65 rows per member, including a per-member stable sort that compacts the rejected
   rows) cost the rest. Not done for lack of time: shrinking the tracked samples (F and dF/dt instead of
   states, recomputing states for the few refined samples by one Tsit5 step), a record indexed per member
   without the sort, and the vmap-over-scalar comparison the issue asks for. Compile: 100-140 s for the first
   chunk shape under this load (the replaced path 100 s in the same run); quiet-machine figure not measured.

16. **The features as bracketing steps, the refinement as a second program** (issue 11, 2026-12-16, second
   session). The carry now holds, per feature, only its bracketing step (start time, length, start state:
   impact peak, active peak, take-off), the record of the rise holds t, F, dF/dt (computed in the loop anyway)
   and the state, and after the loop each peak is refined on its step (one Tsit5 step recomputes its end), the
   band edges and the interior maximum of dF/dt on the 2-3 record rows around them: no `_metrics_one` over the
   65 rows, no per-member sort. Same metrics as before to 4e-15 (impact and active peak, maximum loading rate)
   and 1e-13 s (active time). The loop and the refinement are two compiled programs. A/B runs in one process
   each (`/tmp` copies of the earlier versions; 2 CPU devices; load average 5-12 from other sessions, so only
   ratios within a run compare): at 1024 members a device this version 3,563 simulations/s, note 15's 3,240,
   numba 3,432 (**1.10x** note 15); the split into two programs 2,716 against 2,482 for the one-program
   version at 4096 a device (**1.09x**, numba 4,197 in that run). Where the time goes now, at 4096 members a
   device: the bare integrator (features removed by dead-code elimination) ran **1.90-1.94x numba** in two
   runs (8,529 and 6,010 against 4,485 and 3,105 simulations/s); with the feature tracking and the record
   1.35-1.36x numba (4,202 and 4,912); with the refinement after it 0.65-0.84x. Timed apart (load 11): the
   loop 357 us per member (wall, 2 devices), the refinement 158. In XLA's compiled loop body an iteration is
   48 fusions and 13 small copies, with 12 exps, 12 logs and 1 pow (the jvp of F at the new sample merged with
   the step's last stage); the refinement program is 298 fusions with 68 exps, 68 logs and ~4,900 multiplies
   a member, and its nested forward-mode derivatives (up to d3F/dt3 at ~10 points a member, each a jvp of a
   jvp of a jvp through the vector field and the contact law) vectorize far worse than the loop: per
   operation it costs several times the loop's. Compile of a chunk shape: the loop ~20 s, the refinement
   ~135 s at load 11 (its derivative code is most of the compile). **So the issue's goals (>= 1.5x numba,
   >= 3x the replaced path) are not met** (this run's table above); the bare integrator shows the goal is
   within reach of the loop itself. What is left, not done for lack of time: the refinement's derivatives
   written once for all features in one vectorized pass ((B,)-shaped, no per-member gathers: the features'
   states stacked, F and its derivatives at all of them at once, then the Hermite/Newton arithmetic), which
   would cut most of the 158 us; fewer carried arrays per iteration (the tracking's ~30% of the loop).

17. **Accuracy on wide random draws** (issue 15, 2026-12-16, fourth session; `/tmp` scripts, not kept). 2048
   members, every field 0.3-3x Tables 1-2 (b, d, e at most 4), v0 0.05-3 m/s, numpy seed 7, compared with the
   batch at rtol 1e-10 (363 members whose "active peak" is a second touchdown left out, as in the README).
   Before, the batch at its rtol 1e-6: impact peaks off by more than 1e-5 in 54 members, maximum loading rates
   in 85 (up to 84%), contact times by more than 10 us in 14 (up to 2.7 ms), 5 impact peaks reported at
   50.5-51.4 ms, 1 active peak the smaller of two maxima; `simulate` missed 10 impact peaks that came before
   its first 0.1 ms sample and was 1.1e-4 high on an impact peak next to a cusp (e < 1). Each cause and fix:
   (a) the first step: its error grows like its length^(1 + d), so from 1 us a soft contact (d < 0.3) was off;
   `INITIAL_STEP` 1 ns (impact peaks 54 -> 1, maximum loading rates 85 -> 12, +3 steps); (b) the rise to the
   impact peak at rtol/10 in the batch (`RISE_RTOL`): the maximum loading rate is dF/dt near the x^d
   singularity (12 -> 1, average loading rates 121 -> 61, +1% steps: 605.5 -> 611.9 a member); (c) the
   take-off by bisection on the solution inside its step (24 halvings, each one Tsit5 step from the step's
   start) instead of a Taylor root at the step's start (14 -> 0, worst 0.13 us); (d) the impact window on the
   time of the maximum (the cubic Hermite of the step in the loop, the refined time in `simulate`), not of the
   step or sample interval it starts in; (e) the largest active maximum compared by the cubic's maximum, not
   the step ends; (f) in `simulate`, touchdown counts as rising (dF/dt is computed as 0 there), the geometric
   head of the fine samples starts at 1 ns (the 20% level of a d = 0.23 impact at 72 us comes at ~30 ns), the
   fine samples are saved on every save grid (a 10 us grid had none: 32% high), and the fine window's impact
   peak is polished on the solution. What remains is in the README (Accuracy): flat maxima, whose times no
   practical rtol pins to 10 us (active times beyond 10 us at rtol 1e-6 / 3e-7 / 1e-7 with the old code: 235 /
   108 / 36 of 2003, values within 1e-5), and shoulders of 0.01-0.2 N that one tolerance sees and another does
   not. Lowering the batch's rtol to 3e-7 (1.11x the steps here) was the previous note's open decision: not
   taken, since it fixes neither kind. Cost in time: none measurable: 2048 of these members
   at 1024 a chunk, best of 3 after a warm-up, one version after the other on the quiet machine: 22.2 s before,
   19.8 s after (602.6 and 611.9 steps a member; the bisection replaces the take-off's d2F/dt2).

18. **Maxima on the solution, and the property test in the suite** (issue 15, 2026-12-16, fifth session;
   `/tmp` scripts, not kept; same 2048 members as note 17). The member a fresh clone's property-test run had
   found (b = 0.51, e = 1.81, v0 = 2.31 m/s: the batch's impact peak 2.1e-5 high, 1.9 us early): where v1
   changes sign, sign(v)|v|^e (e < 2) has an unbounded second derivative, and the Newton step on F's
   Taylor series about the interpolant's estimate went astray in a 3.7 us step. Every maximum (the batch's
   two, `simulate`'s impact and active peaks on its grid and the fine window's impact peak) is now found by
   bisection on the sign of dF/dt on the solution (24 halvings, each one Tsit5 step from the interval's
   start, like the take-off), then one Newton step kept inside the bracket (without it two devices' results
   differed by 3e-11 in a time: a trial's sign flipped by one ulp), F taken at that state. `simulate`'s grid
   maxima had not been polished at all (the 0.1 ms interpolant was thought accurate enough): an impact peak
   at 3 ms next to an e = 0.69 cusp was 2.5e-5 low, an active peak at 1 ms with b = 0.65 1.9e-5 low. Against
   the batch at rtol 1e-10, `simulate`'s average loading rates off by more than 1e-5 fell from 156 to 3 and
   its active times beyond 10 us from 96 to 37 (its peak times are now the solution's, not the
   interpolant's); the batch's average loading rates from 61 to 3, its active peaks from 6 to 3 (the
   README's table). A take-off inside `simulate`'s fine window counts where the grid saw none (a 72 us
   flight between the 0.9 and 1.0 ms samples). Cost: a reverse-mode gradient of the impact peak, first
   call with the persistent cache off: 55.6 s before, 59.6 s after (+7%; the curvature in the root's
   derivative is not differentiated); the batch's 2048 members: 14.6 s at rtol 1e-6, 17.2 s at 1e-7 (warm,
   1024 a chunk). The property test had failed in a fresh clone and passed here because hypothesis also
   draws literal constants of the local modules imported so far, which under xdist depend on the tests a
   worker ran first; it now imports every module first. At the batch's rtol 1e-6 it found global errors of
   1-2e-5 (active peaks near 0.2 s): the test compares the two paths at one rtol (simulate's 1e-7), the
   README states the default's numbers. BATCH_RTOL stays 1e-6: 1e-7 would cost 1.18x here.

19. **Two leads measured and not adopted** (issue 11, 2026-12-17; `/tmp` scripts, not kept). One core
   (`taskset`), quiet machine (load ~1), 2048 hard-shoe members, v0 0.2-1.2 m/s, one XLA device, process CPU
   time, best of 5. Where the time goes: the loop 163 ms (966 ns a member-step, 82.4 steps), the refinement
   151 ms, of which the bisections are ~100 ms (none: 48 ms). The numba kernel on the same core: 10,690
   simulations/s (192 ms for 2048), so the loop alone runs at 1.18x numba and loop plus refinement at 0.61x.
   (a) **A bracketed Newton search instead of the 24 halvings** (Newton on dF/dt = 0 for the maxima, on the
   unclipped law or x1 for the take-off, a trial outside the bracket bisecting, done when the bracket is
   below 1e-10 of the step): results equal to the bisections' to 1e-12 in values and 7e-5 us in times on the
   2048 wide draws (4 configurations); 4085 of the 4096 maxima needed 3 evaluations, but others 7, 8 and 28
   (an impact peak at v0 = 0.28 m/s beside the v1 sign change). Under `vmap` a while-loop runs until its
   slowest member is done, so the refinement took 235-256 ms instead of 151. A fixed count of iterations
   cannot keep the bracket's guarantee. What would keep it and gain: Newton for every member, then the
   bisection only for the few not converged, gathered into a small array (not built).
   (b) **XLA recomputing cheap arithmetic.** The issue's prototype (eight `(B,)` arrays, no features)
   compiles to 5,089 arithmetic ops per member and iteration, where a step needs ~900. XLA fuses a cheap
   elementwise producer into every consumer, so each stage's state is recomputed in each fusion that reads
   it. Dividing each stage's increment by `1 / dt` instead of multiplying by `dt` (a division is an
   "expensive" op, which XLA does not duplicate) cut that to 1,960 ops (88 fusions instead of 48). It ran
   1.25-1.5x faster at B = 256-2048: 17,000 simulations/s at 512-1024 a call, 1.6x the numba kernel on the
   same core, against 12,000 without it. The package's loop (state `(8, B)`, each stage stacked) counts
   1,619 ops per member-iteration (each weighted by its rows), is not duplicated, and the same change made no
   difference there (201-217 ms against 227 ms, within the noise). So on this machine the `(8, B)` loop
   already runs at the prototype's speed, and a struct-of-arrays loop with the division would gain ~1.3x on
   the integration alone.
   (c) **Found on the way, fixed**: the contact time's derivative came from a Newton step on F, whose root is
   of order b where the foot leaves as x1 returns to 0 (F ~ x1^b): 1/b of the right derivative (0.76 of it
   for a wide-draw member with b = 1.31, against the reference's central differences). It now comes from
   x1 there and from the unclipped law where the damping term cancels the elastic one at x1 > 0, each a
   simple root (`tests/test_gradients.py`, red before). Left open: for a member of the second kind (b = 1.22,
   d = 0.32, take-off at 243 ms) every derivative is 7.2e-5 larger than the central differences, the same
   factor for all 17 inputs, so the slope of the implicit derivative, or the reference's root, is off by
   that much; the reference's root by events on the unclipped equations gave the same differences.

20. **The refinement's searches: Newton where it is safe, bisection only where it is needed** (issue 11,
   2026-12-17, session 9; `/tmp` scripts, not kept). One core (`taskset`), quiet machine, 2048 hard-shoe members,
   v0 0.2-1.2 m/s, one XLA device, process CPU time, best of 5. Before, the refinement cost as much as the loop
   (193 ms against 163-221 ms; without its 24-halving bisections 52 ms: the bisections were 74% of it, the two
   maxima 2/3 of them, the take-off 1/3). Now (`_batch._maxima`): 4 safeguarded Newton iterations on dF/dt = 0
   from the loop's cubic estimate (each trial one Tsit5 step from the step's start, the bracket shrinking to the
   trial's side, a trial outside it bisecting), the root kept only where dF/dt is confirmed to change sign from
   + to - within 1e-8 of the step around it (two more steps); the rest go to the metrics' bisection, gathered
   (`_batch._redo`: `jnp.nonzero` with a fixed size, a `while_loop` over groups of 1/16 of the problems), so
   that only they pay for it (~5% of the maxima of 2048 wide random draws, none of the benchmark's). The
   take-off keeps the metrics' bisection, run only on the members that took off (gathered a quarter at a
   time). Refinement 193 -> 53 ms; on 2048 wide draws (body 0.3-3x Table 1, wide shoes, v0 0.2-2 m/s, two
   devices) every output has the same NaN pattern as before, times within 5e-11 s, values within 4e-14
   (relative), contact times identical. Tried and not kept: a Newton search for the take-off too, on x1 and on
   the unclipped law (or on log(elastic) - log(-viscous)): the law's root lies within 1e-12 to 1e-6 m of the
   ground wherever b > d (every shoe of Table 2), Newton converges linearly there, and 9-11 of 34 take-offs were
   still unconfirmed after 4-8 iterations. The contact law's log written as a polynomial (`frexp`, 11 terms of
   2 atanh; 3 ulp, 4.0 against 15.6 ns an element alone) made the bare struct-of-arrays prototype 1.2x faster
   (641 -> 530 ns a member-step) and the package's loop 1.5x slower (168 -> 246 ms; XLA fuses the cheap
   polynomial into each consumer), so it is not used. Seen on the way: one XLA device on both cores runs the
   loop slower than one device pinned to one core (8192 members: 3,487 against 5,037 simulations/s: Eigen's
   intra-op threads split ~50 small kernels an iteration), and two processes each pinned to one core did 8192
   members in ~425 ms where one process with two devices took 500-630 ms: the in-process sharding leaves
   20-30% of two cores unused.

21. **The loop's layout: a struct of arrays against a loop over scalars, vmapped** (issue 11, 2026-12-20;
   `python benchmarks/ab_loop_layout.py`, kept). The issue asks to measure both: the package's `_batch._loop`
   on `(B,)` leaves against the same `_loop` on one member's `(1,)` leaves under `jax.vmap` (XLA batches the
   while-loop itself: a per-member iteration count, the record written by a scatter). The loop only, one XLA
   device, hard-shoe members at v0 0.2-1.2 m/s, interleaved, best of 5, quiet machine (load 0.4-0.9): per
   CPU-second of the process the loop over scalars ran at **0.86x, 0.93x and 0.86x** the struct of arrays
   for 2,048, 8,192 and 16,384 members (by wall time 0.81x, 1.19x and 1.10x: the vmapped loop spreads more of
   its kernels over the second core of the one device); every output bitwise equal. An earlier sitting the
   same morning gave 1.08x, 0.99x and 0.94x per CPU-second. **Kept: the struct of arrays** (the same speed
   within the noise, and its record is a slice, not a scatter).

22. **What the loop spent outside the step, and XLA's logarithm** (issue 11, 2026-12-20, session 13; `/tmp`
   scripts except `benchmarks/ab_revisions.py`, kept). Hard-shoe members at v0 0.2-1.2 m/s; one core is `taskset`
   with one XLA device and process time, best of 11-15 interleaved; the machine's speed moved ~1.3x within the
   session, so only figures of one sitting compare. XLA's own trace (`--xla_cpu_enable_xprof_traceme`) of a
   1024-member chunk gave each kernel's time. (a) **The features' brackets**: selecting each feature's bracketing
   step (start time, length, state: 11 rows, three features) with a `where` in every iteration was 25-30% of the
   loop (2 devices, 2048 members: 27.2-31.3 ms against 19.8-21.1 ms with no bracket updated). Each is now updated
   under `lax.cond` on whether any member found its feature in that iteration (`_batch._found`; a feature is found
   once or a few times a member): 20.8-21.4 ms, and the same per iteration (216 against 213 us) as a loop that
   integrates only; outputs bitwise equal. (b) **Chunks launched ahead**: `_run_members` launched a chunk and read
   it before launching the next, so a device that finished its half waited for the other and for the host. Now
   chunk k+1 is launched (JAX dispatches asynchronously) before chunk k is read (`_sweep._launch_chunk`,
   `_finish_chunk`): 8192 members, 1024 a device, 106.1 ms against 97.4 (1.09x). Per-device programs instead of
   `shard_map` (each device its own queue of chunks) ran 94.6 ms: within the noise of (b), and not adopted (the
   multi-process path and the issue's design are `shard_map`'s). (c) **The logarithm**: XLA's CPU `log` costs
   4.3-4.8 ns an element here against 1.3-1.4 for its `exp` and 6-8.5 for `pow(x, 0.2)` (1024 elements, one
   core); the contact law takes two logarithms an evaluation, so they were a quarter of the loop.
   `wobblejax/_fast_log.py`'s `log_positive` (the exponent from the bits, then 2 atanh(s) of the mantissa as its series;
   within 2 ulp of numpy's log, `tests/test_contact.py`) costs 1.2 ns: the loop 17.6 -> 14.3 ms (1.23x), the
   vector field's kernel 22.5 -> 13.5 us. The controller's `(1/err)^(1/5)` is now an exp and that log (its kernel
   16 -> 6 us). It is the loop's only (`_batch._loop_field`): used in every vector field of the refinement,
   `simulate` and the metrics (cc91180), it doubled those programs (the refinement's HLO 1.6M -> 3.0M
   characters, its compile 8-10 -> 13-14 s) and slowed the commands that load them (`bench_commands.py`, one
   sitting: warm `sweep` 2.88 s, `simulate --json` 1.89 s, its stored program's load 1.19 s, against 2.07 s,
   1.71 s and 0.64 s with the log in the loop only, 3c83145), for no speed of the batch (`ab_revisions.py
   3c83145 70caf3b`: 72,558 against 72,167 simulations/s). Both change results by rounding: the benchmark's members by < 1e-14; of 2048 wide random draws
   (note 17's) some take a different step sequence (up to 8% more or fewer steps), moving an active peak by up to
   5.6e-6 (relative), inside the rtol-1e-6 solution's own error (the worst members are 2.7e-5 to 4e-5 from an
   rtol-1e-11 solve, before and after alike). (d) **The maxima's trial steps** (`_batch._steps_to`): one Tsit5 step
   of every problem at once along the last axis, as the loop steps, instead of a vmapped step of one state
   (0.076 against 0.18-0.24 us a member standalone): the maxima's search 1.38 -> 1.22 us a problem. (e) **The
   record of the rise** is written only while some member still rises: the loop 13.9 -> 13.2 ms. Tried and not
   kept: the error norm as whole-array operations, with or without its estimate materialised first (155 -> 164-170
   ns a member-iteration: slower); the state as eight separate `(B,)` arrays (182 against 186 us an iteration: the
   same; note 21) and with note 19's division trick (slower); chunks of 512 and 2048 a device (8192 members: 1.57x
   and 1.53x numba against 1.68x for the default 1024). **Together** (`python benchmarks/ab_revisions.py 4d305d0
   cc91180 24ecd09 --rounds 9`, 10,000 members, 2 devices): 77,246 simulations/s against 46,251 for the session's
   start (1.67x); numba 46,862 in the same run.

**Against the goals**: the verdict under the throughput table is computed from this run. Where the time goes
now (note 22, one core, 1024 members, process time): the loop 13-17 ms (129-167 ns a member-iteration at 100
iterations for 84 accepted steps a member; the physical limit of an accepted step on this machine is 64 ns), the
refinement 5.6-7.6 ms (the maximum loading rate's band and polish ~2.7 ms, the two maxima ~2.3 ms; no take-off in
this work). The machine changed on 2026-12-17: the tables above ran on an AMD EPYC (2 cores); the run before, on
the Intel Xeon @ 2.00GHz of every earlier note (2026-12-17 06:57, c58c3f5), gave 15,536 simulations/s, 2.05x the
replaced path and 0.81x numba. Both CPUs are ~1.6x apart in absolute speed and close in the ratios.
"""

HOWTO = """## Running sweeps at scale (text for the README)

```python
import numpy as np, wobblejax as wj
res = wj.sweep(wj.Body(), wj.Shoe.hard(), v0=np.linspace(0.2, 1.2, 10_000), out="runs/v0", resume=True)
res.to_csv("v0.csv"); res.plot("v0.png")
```
`wobblejax sweep v0=0.2:1.2:10000 k1=4e3,6e3,8e3 --csv out.csv --plot out.png --out runs/v0 --resume`

- **All CPU cores**: XLA gives one CPU device per process by default; start Python with
  `XLA_FLAGS=--xla_force_host_platform_device_count=$(nproc)` and the batch axis is sharded over all of them.
- **GPU box**: install `jax[cuda12]`; the same call shards over every GPU that `jax.devices()` lists
  (raise `chunk_size`, e.g. 65536 members per device, to fill a GPU).
- **Several hosts**: a Dask cluster, `wj.sweep(..., scheduler="tcp://host0:8786")` (docs/sweeps.md).
- **Kill and resume**: with `out=DIR` every finished chunk is written atomically to `DIR/chunk_NNNNNN.npz` beside
  a manifest fingerprinting the batch; `resume=True` reads them back and computes only the missing chunks.
- **Benchmark**: `python benchmarks/bench_sweep.py` (needs the `bench` extra) rewrites this file.
"""

GRID_SAVE_DT = 2.5e-4  # s, after the 50 ms impact window, for the grid-based competitors
RTOL_COMPILED = 1e-6  # the compiled kernel's and scipy's tolerance (issue 3)
def _rtol_text(rtol: float) -> str:
    return f"{rtol:.0e}".replace("e-0", "e-")


RTOL_BATCH, RTOL_GRID = _rtol_text(_sweep.BATCH_RTOL), _rtol_text(_sweep.DEFAULT_RTOL)  # wobblejax's defaults
REPEAT = 3  # timings are the best of 3 warm runs (the shared machine is noisy), naive diffrax's one
ATOL_COMPILED = 1e-10


def _timed(fn, *args, repeat=1):
    best = np.inf
    out = None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn(*args)
        jax.block_until_ready(out) if not isinstance(out, wj.BatchResult) else None
        best = min(best, time.perf_counter() - t)
    return best, out


# ---------------------------------------------------------------------------------------------- runs


def run_wobblejax(v0s, *, devices=None, save_dt=_sweep.BATCH_SAVE_DT, chunk_size=None, repeat=REPEAT):
    body, shoe = wj.Body(), wj.Shoe.hard()
    kw = dict(devices=devices, save_dt=save_dt, chunk_size=chunk_size, progress=False)
    ndev = len(devices or jax.devices())
    warm = min(len(v0s), (chunk_size or _sweep.MEMBERS_PER_DEVICE * ndev))
    wj.simulate_batch(body, shoe, v0s[:warm], **kw)  # compile the chunk shape
    seconds, res = _timed(lambda: wj.simulate_batch(body, shoe, v0s, **kw), repeat=repeat)
    return seconds, res


def run_naive(v0s):
    """Naive diffrax use: one vmap over the whole batch, dense SaveAt (0.1 ms), metrics after."""
    body, shoe = wj.Body(), wj.Shoe.hard()
    solve = jax.jit(jax.vmap(lambda v: wj.simulate(body, shoe, v0=v, throw=False)))
    device = jax.devices()[0]
    x = jax.device_put(np.asarray(v0s), device)
    solve_c = solve.lower(x).compile()
    runs_shape = jax.eval_shape(solve, x)
    met_c = jax.jit(wj.metrics).lower(runs_shape).compile()

    def go():
        return met_c(solve_c(x))

    seconds, m = _timed(go)
    return seconds, m


def run_numba(v0s, ts, at_steps=False, rtol=RTOL_COMPILED):
    p = nk.param_vector(ref.TABLE1, ref.HARD)
    params = np.tile(p, (len(v0s), 1))
    nk.simulate_batch(params[:4], v0s[:4], ts, rtol, ATOL_COMPILED, at_steps)  # compile
    seconds, out = _timed(lambda: nk.simulate_batch(params, v0s, ts, rtol, ATOL_COMPILED, at_steps),
                          repeat=REPEAT)  # fmt: skip
    return seconds, out


def run_replaced(v0s, chunk_per_device=1024):
    """The batch path the fused integrator replaced (issue 11): ``simulate``'s diffrax solve vmapped,
    saving at the solver's steps into a step buffer, then the metrics (``_sweep._grid_chunk()``), chunks of
    1024 per device sharded over every device. Returns (seconds, impact peaks)."""
    body, shoe = wj.Body(), wj.Shoe.hard()
    mesh = _sweep._mesh()
    sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("batch"))
    members = {f: np.full(len(v0s), float(getattr(body, f))) for f in wj.Body.FIELDS}
    members.update({f: np.full(len(v0s), float(getattr(shoe, f))) for f in wj.Shoe.FIELDS})
    members["v0"] = np.asarray(v0s)
    chunk = chunk_per_device * len(jax.devices())

    def go():
        peaks = []
        for s in range(0, len(v0s), chunk):
            part = {k: jax.device_put(v[s : s + chunk], sharding) for k, v in members.items()}
            m, _, _ = _sweep._grid_chunk()(part, jnp.float64(2.0), jnp.float64(_sweep.BATCH_RTOL), jnp.float64(1e-10),
                                    t1=0.25, save_dt=None, max_steps=256)  # fmt: skip
            peaks.append(m.impact_peak)
        return np.concatenate([np.asarray(p) for p in jax.block_until_ready(peaks)])

    go()  # compile
    return _timed(go, repeat=REPEAT)


ARITHMETIC = {"add", "sub", "mul", "div", "max", "min", "neg", "abs", "sqrt", "integer_pow", "sign", "square"}


def step_op_counts():
    """(exps, logs, other arithmetic) of one loop iteration's numerics per member: the Tsit5 step (six
    new vector-field evaluations), the error norm and the controller's power (an exp and a log, as the
    loop takes it), counted in its jaxpr; a call of the package's logarithm (``_fast_log.log_positive``, a
    ``custom_jvp`` of bit arithmetic and a series) counts as one log, its inside not at all."""
    from wobblejax import _batch
    from wobblejax._fast_log import log_positive
    from wobblejax._model import vector_field

    args = (wj.Body(), wj.Shoe.hard(), 2.0)

    def iteration(t, h, y, k):
        y1, y_error, _, k1, _ = _batch.Tsit5().step(_batch._LOOP_TERM, t, t + h, y, args, k, False)
        scale = 1e-10 + 1e-6 * jnp.maximum(jnp.abs(y), jnp.abs(y1))
        err = jnp.sqrt(sum((y_error[i] / scale[i]) ** 2 for i in range(8)) / 8)
        return y1, k1, 0.9 * jnp.exp(-0.2 * log_positive(err))

    y = jnp.full(8, 0.01)
    counts: dict[str, int] = {}
    for eqn in jax.make_jaxpr(iteration)(0.0, 1e-4, y, vector_field(0.0, y, args)).jaxpr.eqns:
        name = "log" if eqn.primitive.name == "custom_jvp_call" else eqn.primitive.name
        counts[name] = counts.get(name, 0) + int(np.prod(eqn.outvars[0].aval.shape))
    pows = counts.get("pow", 0)
    return counts.get("exp", 0) + pows, counts.get("log", 0) + pows, sum(v for k, v in counts.items() if k in ARITHMETIC)


def op_costs(n=4096, reps=64):
    """Seconds per element of a float64 exp, a log (the package's, ``_fast_log.log_positive``, as the loop
    takes it) and an arithmetic operation on one XLA device (independent operations fused over n
    elements: throughput, as in the loop)."""
    from wobblejax._fast_log import log_positive

    x = jax.device_put(jnp.linspace(0.5, 1.5, n), jax.devices()[0])
    kernels = {
        "exp": (lambda x: sum(jnp.exp(x * (1.0 + 1e-3 * i)) for i in range(reps)), 1),
        "log": (lambda x: sum(log_positive(x + 1e-3 * i) for i in range(reps)), 1),
        "arithmetic": (lambda x: sum(x * (1.0 + 1e-3 * i) for i in range(reps)), 2),
    }
    out = {}
    for name, (fn, ops) in kernels.items():
        f = jax.jit(fn)
        f(x).block_until_ready()
        seconds, _ = _timed(lambda f=f: [f(x) for _ in range(20)][-1], repeat=5)
        out[name] = seconds / 20 / (n * reps * ops)
    return out


def run_scipy(v0s, ts):
    """solve_ivp (RK45, the same tolerance as the kernel) in a Python loop; same peak extraction."""
    from scipy.integrate import solve_ivp

    p = nk.param_vector(ref.TABLE1, ref.HARD)
    out = np.empty((len(v0s), 4))
    scratch = np.empty(8)
    t = time.perf_counter()
    for i, v0 in enumerate(v0s):
        sol = solve_ivp(ref.rhs, (0.0, ts[-1]), [0.0] * 4 + [v0] * 4, method="RK45", t_eval=ts,
                        rtol=RTOL_COMPILED, atol=ATOL_COMPILED, args=(ref.TABLE1, ref.HARD, 2.0))  # fmt: skip
        ys = sol.y.T
        f = ref.grf(ys[:, 0], ys[:, 4], ref.HARD, 2.0)
        out[i] = _peaks(ts, f, ys, p, scratch)
    return time.perf_counter() - t, out


def _peaks(ts, f, ys, p, scratch):
    inner = np.arange(1, len(ts) - 1)
    is_max = (f[inner] > f[inner - 1]) & (f[inner] >= f[inner + 1]) & (ts[inner] <= 0.05)
    if not is_max.any():
        return [np.nan] * 4
    imp = inner[is_max][0]
    dfs = np.zeros(len(ts))
    for j in (imp - 1, imp, imp + 1):
        dfs[j] = nk._dfdt(np.ascontiguousarray(ys[j]), p, scratch)
    t_imp, f_imp = nk._refine(ts, f, dfs, imp)
    after = inner[(inner > imp) & (f[inner] < f[inner - 1]) & (f[inner] <= f[inner + 1])]
    if not after.size:
        return [f_imp, t_imp, np.nan, np.nan]
    act = after[0] + 1 + int(np.argmax(f[after[0] + 1 :]))
    if act >= len(ts) - 1:
        return [f_imp, t_imp, np.nan, np.nan]
    for j in (act - 1, act, act + 1):
        dfs[j] = nk._dfdt(np.ascontiguousarray(ys[j]), p, scratch)
    t_act, f_act = nk._refine(ts, f, dfs, act)
    return [f_imp, t_imp, f_act, t_act]


# ---------------------------------------------------------------------------------------------- main


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small sizes (smoke test)")
    parser.add_argument("--out", default=str(HERE / "results_sweep.md"))
    args = parser.parse_args(argv)

    n_main = 2_000 if args.quick else 10_000
    n_scipy = 10 if args.quick else 40
    n_naive = 500 if args.quick else 2_000
    scaling = [1_000, 10_000] if args.quick else [1_000, 10_000, 100_000, 1_000_000]
    n_ablation = 2_048 if args.quick else 8_192

    v0s = np.linspace(0.2, 1.2, n_main)
    ts = _sweep.save_times(0.25, GRID_SAVE_DT)  # the save grid of the grid-based competitors
    devices = jax.devices()
    print(f"{len(devices)} XLA CPU devices; {n_main} members", flush=True)
    lines = []
    load_start = os.getloadavg()[0]

    t = time.perf_counter()
    wj.simulate_batch(wj.Body(), wj.Shoe.hard(), v0s[: _sweep.MEMBERS_PER_DEVICE * len(devices)], progress=False)
    t_first = time.perf_counter() - t  # the first chunk: both programs compiled, then run
    t_wj, res = run_wobblejax(v0s)
    t_compile = t_first - t_wj * min(1.0, _sweep.MEMBERS_PER_DEVICE * len(devices) / n_main)
    print(f"wobblejax batch: {t_wj:.2f} s (first chunk {t_first:.1f} s)", flush=True)
    t_nb_grid, nb = run_numba(v0s, ts)
    t_nb, nb_steps = run_numba(v0s, ts, at_steps=True)
    print(f"numba DP5(4):    {t_nb_grid:.2f} s on the grid, {t_nb:.2f} s at its steps", flush=True)
    t_old, old_peaks = run_replaced(v0s)
    print(f"replaced path:   {t_old:.2f} s", flush=True)
    t_wj2, _ = run_wobblejax(v0s)  # again after the others: the machine is shared
    t_nb2, _ = run_numba(v0s, ts, at_steps=True)
    t_wj, t_nb = min(t_wj, t_wj2), min(t_nb, t_nb2)
    sub = v0s[np.linspace(0, n_main - 1, n_scipy).round().astype(int)]
    t_sp_sub, sp = min((run_scipy(sub, ts) for _ in range(REPEAT)), key=lambda r: r[0])
    t_sp = t_sp_sub * n_main / n_scipy
    print(f"scipy loop:      {t_sp_sub:.2f} s for {n_scipy} -> {t_sp:.1f} s for {n_main}", flush=True)
    t_nv, nv = run_naive(np.linspace(0.2, 1.2, n_naive))
    t_nv_scaled = t_nv * n_main / n_naive
    print(f"naive diffrax:   {t_nv:.2f} s for {n_naive}", flush=True)

    # Accuracy cross-checks (same model, three integrators).
    m = res.metrics
    d_nb_imp = np.nanmax(np.abs(nb[:, 0] / m.impact_peak - 1))
    d_nb_act = np.nanmax(np.abs(nb[:, 2] / m.active_peak - 1))
    d_nbs_imp = np.nanmax(np.abs(nb_steps[:, 0] / m.impact_peak - 1))
    d_old_imp = np.nanmax(np.abs(old_peaks / m.impact_peak - 1))
    idx = np.searchsorted(v0s, sub)
    d_sp_imp = np.nanmax(np.abs(sp[:, 0] / m.impact_peak[idx] - 1))
    batch_naive = wj.simulate_batch(wj.Body(), wj.Shoe.hard(), np.linspace(0.2, 1.2, n_naive), progress=False)
    d_nv_imp = np.nanmax(np.abs(np.asarray(nv.impact_peak) / batch_naive.metrics.impact_peak - 1))
    d_nv_act = np.nanmax(np.abs(np.asarray(nv.active_peak) / batch_naive.metrics.active_peak - 1))

    # One device against all of them, and the chunk size (same members).
    va = np.linspace(0.2, 1.2, n_ablation)
    t_one, _ = run_wobblejax(va, devices=devices[:1])
    t_all, _ = run_wobblejax(va, devices=devices)
    chunk_rows = []
    for per_device in (1024, 2048, 4096):
        t_c, _ = run_wobblejax(va, chunk_size=per_device * len(devices))
        chunk_rows.append((per_device, t_c))
    print("ablation done", flush=True)

    # Linear scaling of the wobblejax batch.
    scale_rows = []
    for n in scaling:
        t_s, r = run_wobblejax(np.linspace(0.2, 1.2, n), repeat=REPEAT if n <= 10_000 else 1)
        scale_rows.append((n, t_s, int((r.status != 0).sum())))
        print(f"scaling {n}: {t_s:.2f} s", flush=True)

    # The physical limit: one accepted step's exps, logs and arithmetic at this machine's cost of each.
    exps, logs, arith = step_op_counts()
    cost = op_costs()
    step_ns = (exps * cost["exp"] + logs * cost["log"] + arith * cost["arithmetic"]) * 1e9
    steps = float(np.mean(res.num_steps))
    limit = len(devices) / (steps * step_ns * 1e-9)  # one device per core
    load_end = os.getloadavg()[0]

    thr = lambda n, t: n / t  # noqa: E731
    jax_version = f"jax {jax.__version__}, jaxlib {jax.lib.__version__}" if hasattr(jax, "lib") else jax.__version__
    import diffrax
    import numba

    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                cwd=HERE).stdout.strip()  # fmt: skip
    except OSError:
        commit = "?"
    lines += [
        "# Batch-sweep benchmark (issue 3)",
        "",
        f"Written by `python benchmarks/bench_sweep.py` on {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC"
        + (" (--quick)" if args.quick else "") + ".",
        "",
        f"- machine: {cpu_name()}, {os.cpu_count()} cores ({platform.system()} {platform.release()}); "
        f"load average {load_start:.1f} at the start, {load_end:.1f} at the end (2 cores shared with other sessions: absolute figures move between runs, ratios taken in this run compare)",
        f"- {jax_version}, diffrax {diffrax.__version__}, numba {numba.__version__}, numpy {np.__version__}, "
        f"Python {platform.python_version()}; git {commit}",
        f"- XLA: {len(devices)} CPU devices (`XLA_FLAGS={os.environ.get('XLA_FLAGS', '')}`), float64",
        "- work: full 0.25 s hard-shoe simulations (Table 1 body), v0 from 0.2 to 1.2 m/s, impact and active "
        f"peaks; wobblejax samples at its solver steps; grid-based competitors sample "
        f"{len(ts)} save times (0.1 ms in the 50 ms impact window, 0.25 ms after); all timings warm",
        "",
        "## Throughput",
        "",
        "| implementation | members | seconds | simulations/s | wobblejax is |",
        "|---|---:|---:|---:|---:|",
        f"| wobblejax `simulate_batch`: the fused batch integrator (Tsit5, rtol {RTOL_BATCH}, default accuracy; "
        f"chunks sharded over {len(devices)} devices) | {n_main} | {t_wj:.2f} | {thr(n_main, t_wj):,.0f} | 1 |",
        f"| the batch path it replaced (simulate's diffrax solve vmapped, step buffer, metrics after; "
        f"sharded, 1024 per device) | {n_main} | {t_old:.2f} | {thr(n_main, t_old):,.0f} | **{t_old / t_wj:.2f}x** |",
        f"| numba Dormand-Prince 5(4), rtol 1e-6, `prange` over {os.cpu_count()} cores, peaks from its own "
        f"steps | {n_main} | {t_nb:.2f} | {thr(n_main, t_nb):,.0f} | **{t_nb / t_wj:.2f}x** |",
        f"| the same numba kernel sampling a {len(ts)}-point grid with its dense output | {n_main} | "
        f"{t_nb_grid:.2f} | {thr(n_main, t_nb_grid):,.0f} | {t_nb_grid / t_wj:.2f}x |",
        f"| scipy `solve_ivp` RK45, rtol 1e-6, Python loop ({n_scipy} members, extrapolated) | {n_main} | "
        f"{t_sp:.1f} | {thr(n_main, t_sp):,.0f} | **{t_sp / t_wj:.0f}x** |",
        f"| naive diffrax: one `vmap` over the whole batch, dense SaveAt (2501 samples), one device ({n_naive} "
        f"members, extrapolated) | {n_main} | {t_nv_scaled:.2f} | {thr(n_naive, t_nv):,.0f} | **{t_nv_scaled / t_wj:.1f}x** |",
        f"| physical limit on paper: {steps:.0f} accepted steps a member, each {exps} exps, {logs} logs and "
        f"{arith} other float64 operations, at this run's measured cost of each on one XLA device "
        f"(exp {cost['exp'] * 1e9:.1f} ns, log {cost['log'] * 1e9:.1f} ns, other {cost['arithmetic'] * 1e9:.2f} ns: "
        f"{step_ns:.0f} ns a member-step), {len(devices)} cores | {n_main} | {n_main / limit:.2f} | {limit:,.0f} | "
        f"{limit / thr(n_main, t_wj):.2f}x below it |",
        "",
        "Ratios are wobblejax throughput / the other's throughput (issue 11's goals: >= 1.5x numba at its own "
        f"steps, >= 3x the replaced path; measured: **{t_nb / t_wj:.2f}x** and **{t_old / t_wj:.2f}x**, so "
        + ("both goals are met" if t_nb / t_wj >= 1.5 and t_old / t_wj >= 3 else
           "the numba goal is met, the replaced-path goal is not" if t_nb / t_wj >= 1.5 else
           "the replaced-path goal is met, the numba goal is not" if t_old / t_wj >= 3 else "neither goal is met")
        + "). wobblejax and numba: best of 3 warm runs, twice, interleaved with the others; scipy best of 3; naive "
        f"diffrax one. Compile of the default chunk shape ({_sweep.MEMBERS_PER_DEVICE} members a device: the loop "
        f"and the refinement, two programs): {t_compile:.0f} s at this load. Mean accepted steps per member: wobblejax "
        f"{np.mean(res.num_steps):.0f}, numba {np.mean(nb_steps[:, 4]):.0f}. The physical limit counts only the "
        "step's own arithmetic (no loop, no lockstep wait for a chunk's slowest member, no feature tracking), "
        "so the distance to it is the whole overhead of the batch.",
        "",
        "Agreement of the peaks (same model, different integrators): "
        f"numba (grid) vs wobblejax impact {d_nb_imp:.1e}, active {d_nb_act:.1e}, numba (steps) impact "
        f"{d_nbs_imp:.1e} (max relative; numba runs at rtol 1e-6); the replaced path vs wobblejax impact "
        f"{d_old_imp:.1e}; scipy vs wobblejax impact {d_sp_imp:.1e}; naive (simulate's 0.1 ms grid) vs the batch "
        f"(solver steps): impact {d_nv_imp:.1e}, active {d_nv_act:.1e}. "
        f"Failed members in the wobblejax batch: {int((res.status != 0).sum())}.",
        "",
        f"## Devices and chunk size ({n_ablation} members)",
        "",
        "| configuration | seconds | simulations/s |",
        "|---|---:|---:|",
        f"| one XLA CPU device | {t_one:.2f} | {thr(n_ablation, t_one):,.0f} |",
        f"| {len(devices)} devices (`shard_map`, the default) | {t_all:.2f} | {thr(n_ablation, t_all):,.0f} |",
        *[f"| {len(devices)} devices, {c} members a device a chunk | {t:.2f} | {thr(n_ablation, t):,.0f} |"
          for c, t in chunk_rows],
        "",
        "## Scaling with batch size (wobblejax, default configuration)",
        "",
        "| members | seconds | microseconds per member | failed |",
        "|---:|---:|---:|---:|",
        *[f"| {n:,} | {t:.3f} | {t / n * 1e6:.1f} | {f} |" for n, t, f in scale_rows],
        "",
        NOTES,
        HOWTO,
    ]
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
