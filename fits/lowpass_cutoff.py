"""Which low-pass cutoff should the force-plate metrics be read after? A measurement on the shared trials.

Run from the repository root: ``python fits/lowpass_cutoff.py [--data DIR]`` (default
``../shared/data/rbds``, the three RBDS trials; the shipped runner 8 alone where that folder is absent).
Writes ``fits/lowpass_cutoff.png`` and ``fits/lowpass_cutoff.md``. Three measurements, each over the
cutoffs 20-140 Hz of the package's zero-lag 4th-order Butterworth (``wj.lowpass``):

1. Residual analysis (Winter 2009, section 3.4.4.3): the RMS of raw minus filtered force over the
   stances, against the cutoff. Where only noise is removed the residual falls along a straight line;
   the line's intercept at 0 Hz is the noise's RMS, and the cutoff where the residual meets it is
   Winter's choice. The noise's SD is read from the residual above 100 Hz (a third of the band of
   white noise at 300 Hz), as a check.
2. The per-trial medians of the impact peak, its time, the instantaneous (max) loading rate and the
   count of stances with an impact peak, against the cutoff: a cutoff too low moves them (it flattens
   the impact), one too high lets noise in (more, earlier "peaks", higher loading rates).
3. Recovery: a model GRF whose impact peak lies where real ones do (Table 1 scaled to 69 kg, Table
   2's hard shoe with a and c a tenth, v0 1 m/s: an impact at ~32 ms), sampled at 300 Hz at random
   sample phases, plus Gaussian noise of the SD measured in 1 on the shipped trial; the median error
   of the stance metrics against the model's own (``wj.metrics``) over 40 stances.

The verdict (the default's support) is computed from these numbers.
"""

from __future__ import annotations

import argparse
import datetime
import math
import platform
from pathlib import Path

import numpy as np

import wobblejax as wj
from wobblejax._lowpass import DEFAULT_LOWPASS_HZ

HERE = Path(__file__).resolve().parent
CUTOFFS = np.array([20, 25, 30, 35, 40, 45, 50, 60, 70, 80, 100, 120, 140], float)
TRIALS = [("RBDS008runT35forces.txt", 69.0, "runner 8, 3.5 m/s, rearfoot"),
          ("RBDS002runT25forces.txt", 80.0, "runner 2, 2.5 m/s, midfoot"),
          ("RBDS002runT45forces.txt", 80.0, "runner 2, 4.5 m/s, forefoot")]  # fmt: skip
GOALS = {"impact_peak": 0.02, "impact_time_s": 0.002, "max_loading_rate": 0.10}  # the recovery goals
RATE = 300.0


def residuals(trace, found, cutoffs):
    """RMS (N) of raw minus filtered force over the stances' samples, per cutoff."""
    inside = np.zeros(trace.force.size, bool)
    for s in found:
        inside[s.first : s.last + 1] = True
    return np.array([np.sqrt(np.mean((trace.force - wj.lowpass(trace, fc).force)[inside] ** 2)) for fc in cutoffs])


def winter(cutoffs, res, fit_from=60.0, fit_to=100.0):
    """Winter's residual analysis: the noise line fitted over [fit_from, fit_to] Hz, its intercept (N)
    and the cutoff (Hz) where the residual curve falls to it (linear between the cutoffs)."""
    use = (cutoffs >= fit_from) & (cutoffs <= fit_to)
    slope, intercept = np.polyfit(cutoffs[use], res[use], 1)
    below = np.flatnonzero(res <= intercept)
    k = int(below[0])
    fc = np.interp(intercept, [res[k], res[k - 1]], [cutoffs[k], cutoffs[k - 1]]) if k > 0 else cutoffs[0]
    return float(intercept), float(fc), float(slope)


def synthetic_trace(noise_sd, n_stances=40, seed=0):
    """A treadmill-like trace (300 Hz): model stances (impact ~32 ms) with flights between, random
    sample phases, Gaussian noise of ``noise_sd`` N on the stances. Returns (trace, model metrics)."""
    body, base = wj.Body.for_mass(69.0), wj.Shoe.hard()
    shoe = wj.Shoe(a=base.a * 0.1, b=base.b, c=base.c * 0.1, d=base.d, e=base.e)
    run = wj.simulate(body, shoe, v0=1.0, t1=0.25, save_dt=1e-5)
    m = wj.metrics(run)
    ts, grf = np.asarray(run.ts), np.asarray(run.grf)
    t_act = float(m.active_time)
    fall = 0.1  # s: a half-cosine from the active peak to zero (the passive model cannot take off)
    rng = np.random.default_rng(seed)
    dt = 1 / RATE
    pieces, t0 = [np.zeros(30)], 30 * dt
    for _ in range(n_stances):
        phase = rng.uniform(0, dt)
        t = np.arange(phase, t_act + fall, dt)
        f = np.interp(np.minimum(t, t_act), ts, grf)
        tail = t > t_act
        f[tail] = float(m.active_peak) * 0.5 * (1 + np.cos(np.pi * (t[tail] - t_act) / fall))
        f = f + rng.normal(0, noise_sd, f.size) * (f > 0)
        pieces += [np.maximum(f, 0.0), np.zeros(30)]
        t0 += (t.size + 30) * dt
    force = np.concatenate(pieces)
    trace = wj.ForcePlate(time=np.arange(force.size) / RATE, force=force, rate=RATE, source="synthetic")
    truth = {"impact_peak": float(m.impact_peak), "impact_time_s": float(m.impact_time),
             "max_loading_rate": float(m.max_loading_rate)}  # fmt: skip
    return trace, truth


def recovery(trace, truth, cutoffs):
    """Median errors of the stance metrics against the model's, per cutoff (None: raw samples): relative
    for the peak and the loading rate, in s for the time; NaN where fewer than half have an impact peak."""
    rows = []
    for fc in cutoffs:
        found = wj.stances(trace, lowpass=fc)
        peak, time, rate = (found.metric(k) for k in ("impact_peak_N", "impact_time_s", "max_loading_rate_N_per_s"))
        seen = np.isfinite(peak)
        if seen.sum() < len(found) / 2:
            rows.append((math.nan, math.nan, math.nan, int(seen.sum())))
            continue
        rows.append((float(np.median(peak[seen])) / truth["impact_peak"] - 1,
                     float(np.median(time[seen])) - truth["impact_time_s"],
                     float(np.median(rate[seen])) / truth["max_loading_rate"] - 1, int(seen.sum())))  # fmt: skip
    return np.array(rows)


def trial_metrics(trace, mass, cutoffs):
    """Per cutoff (None first: raw): median impact peak (N), time (s), max loading rate (N/s), stances with a peak."""
    out = []
    for fc in [None, *cutoffs]:
        found = wj.stances(trace, mass=mass, lowpass=fc)
        peak = found.metric("impact_peak_N")
        seen = np.isfinite(peak)
        out.append((np.median(peak[seen]) if seen.any() else math.nan,
                    np.median(found.metric("impact_time_s")[seen]) if seen.any() else math.nan,
                    np.nanmedian(found.metric("max_loading_rate_N_per_s")) if seen.any() else math.nan,
                    int(seen.sum()), len(found)))  # fmt: skip
    return np.array(out)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default=str(HERE.parent.parent / "shared" / "data" / "rbds"))
    args = parser.parse_args(argv)
    data = Path(args.data)
    trials = [(data / name, mass, label) for name, mass, label in TRIALS if (data / name).exists()]
    if not trials:
        trials = [(wj.example_trial(), 69.0, TRIALS[0][2])]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(15, 8.5), layout="constrained")
    ax_res, ax_peak, ax_rate = axes[0]
    ax_count, ax_time, ax_rec = axes[1]
    lines = []
    noise_sd = None
    winter_fc = []
    table = []
    for k, (path, mass, label) in enumerate(trials):
        trace = wj.read_force_plate(path, rate=RATE, vertical="Fy")
        found = wj.stances(trace, mass=mass, lowpass=None)
        res = residuals(trace, found, CUTOFFS)
        intercept, fc, _ = winter(CUTOFFS, res)
        winter_fc.append(fc)
        sd = float(res[CUTOFFS == 100][0] * math.sqrt(3))
        noise_sd = sd if noise_sd is None else noise_sd
        color = f"C{k}"
        name = f"{label}: noise {intercept:.0f} N, Winter {fc:.0f} Hz"
        ax_res.plot(CUTOFFS, res, "o-", color=color, ms=3, label=name)
        ax_res.axhline(intercept, color=color, lw=0.7, ls=":")
        tm = trial_metrics(trace, mass, CUTOFFS)
        for ax, col, scale in ((ax_peak, 0, 1.0), (ax_time, 1, 1e3), (ax_rate, 2, 1e-3)):
            ax.plot(CUTOFFS, tm[1:, col] * scale, "o-", color=color, ms=3, label=label)
            ax.axhline(tm[0, col] * scale, color=color, lw=0.8, ls="--")
        ax_count.plot(CUTOFFS, 100 * tm[1:, 3] / tm[1:, 4], "o-", color=color, ms=3, label=label)
        ax_count.axhline(100 * tm[0, 3] / tm[0, 4], color=color, lw=0.8, ls="--")
        at = {fc: row for fc, row in zip([None, *CUTOFFS], tm)}
        table.append((label, at, intercept, fc, sd))
    trace, truth = synthetic_trace(noise_sd)
    rec = recovery(trace, truth, CUTOFFS)
    raw = recovery(trace, truth, [None])[0]
    ax_rec.plot(CUTOFFS, 100 * np.abs(rec[:, 0]), "o-", label="|impact peak error| (%)")
    ax_rec.plot(CUTOFFS, 1e3 * np.abs(rec[:, 1]), "s-", label="|impact time error| (ms)")
    ax_rec.plot(CUTOFFS, 100 * np.abs(rec[:, 2]), "^-", label="|max loading rate error| (%)")
    for y, style in ((2, "C0"), (10, "C2")):
        ax_rec.axhline(y, color=style, lw=0.7, ls=":")
    ax_rec.set_ylim(0, 30)
    for ax in axes.flat:
        ax.axvline(DEFAULT_LOWPASS_HZ, color="0.4", lw=1.0)
        ax.grid(alpha=0.3)
        ax.set_xlabel("low-pass cutoff (Hz)")
    ax_res.set_ylabel("RMS raw - filtered over the stances (N)")
    ax_res.set_title("1. residual analysis (dotted: noise level, the line's intercept)", fontsize=10)
    ax_peak.set_ylabel("median impact peak (N)")
    ax_peak.set_title("2. impact peak (dashed: raw samples)", fontsize=10)
    ax_rate.set_ylabel("median max loading rate, 20-80% (kN/s)")
    ax_rate.set_title("2. instantaneous loading rate (dashed: raw samples)", fontsize=10)
    ax_count.set_ylabel("stances with an impact peak (%)")
    ax_count.set_title("2. stances with an impact peak (dashed: raw)", fontsize=10)
    ax_time.set_ylabel("median impact time (ms)")
    ax_time.set_title("2. impact time (dashed: raw samples)", fontsize=10)
    ax_rec.set_ylabel("median error against the model's own")
    ax_rec.set_title(f"3. a model stance + {noise_sd:.0f} N noise at 300 Hz (40 stances)", fontsize=10)
    for ax in (ax_res, ax_peak, ax_rec):
        ax.legend(fontsize=8)
    fig.suptitle(f"Which cutoff? Grey line: the default, {DEFAULT_LOWPASS_HZ:g} Hz (4th-order zero-lag Butterworth)")
    fig.savefig(HERE / "lowpass_cutoff.png", dpi=90)

    i_def = int(np.flatnonzero(CUTOFFS == DEFAULT_LOWPASS_HZ)[0])
    meets = {fc: abs(r[0]) <= GOALS["impact_peak"] and abs(r[1]) <= GOALS["impact_time_s"]
             and abs(r[2]) <= GOALS["max_loading_rate"] for fc, r in zip(CUTOFFS, rec)}  # fmt: skip
    passing = [fc for fc in CUTOFFS if meets[fc]]
    above_winter = DEFAULT_LOWPASS_HZ >= max(winter_fc)
    lines += [
        "# The low-pass cutoff of the force-plate metrics: a measurement",
        "",
        f"Written by `python fits/lowpass_cutoff.py` on {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC "
        f"({platform.machine()}, wobblejax {wj.__version__}); the figure is `lowpass_cutoff.png`.",
        "",
        "## 1. Residual analysis (Winter 2009)",
        "",
        "| trial | noise RMS (the line's intercept) | Winter's cutoff | noise SD from the residual above 100 Hz |",
        "|---|---|---|---|",
        *[f"| {label} | {ic:.1f} N | {fc:.0f} Hz | {sd:.1f} N |" for label, _, ic, fc, sd in table],
        "",
        "## 2. The metrics as the cutoff moves (medians over the stances; impact peaks where there is one)",
        "",
        "| trial | cutoff | stances with an impact peak | impact peak (N) | impact time (ms) "
        "| max loading rate (kN/s) |",
        "|---|---|---|---|---|---|",
    ]
    for label, at, *_ in table:
        for fc in (None, 30.0, 40.0, 50.0, 70.0, 100.0):
            p, t, r, n, total = at[fc]
            lines.append(f"| {label} | {'raw' if fc is None else f'{fc:g} Hz'} | {int(n)} of {int(total)} | {p:.0f} | "
                         f"{t * 1e3:.1f} | {r / 1e3:.1f} |")  # fmt: skip
    lines += [
        "",
        f"## 3. Recovery of a model's own metrics from 300 Hz samples with {noise_sd:.1f} N of noise",
        "",
        f"The model: impact peak {truth['impact_peak']:.0f} N at {truth['impact_time_s'] * 1e3:.1f} ms, max loading "
        f"rate {truth['max_loading_rate'] / 1e3:.1f} kN/s. Goals: peak within 2%, time within 2 ms, loading rate "
        "within 10% (medians over 40 stances).",
        "",
        "| cutoff | impact peak error | impact time error | max loading rate error | stances with a peak | goals |",
        "|---|---|---|---|---|---|",
        f"| raw | {100 * raw[0]:+.1f}% | {raw[1] * 1e3:+.2f} ms | {100 * raw[2]:+.1f}% | {int(raw[3])} of 40 | "
        f"{'met' if abs(raw[0]) <= 0.02 and abs(raw[1]) <= 0.002 and abs(raw[2]) <= 0.1 else 'missed'} |",
        *[f"| {fc:g} Hz | {100 * r[0]:+.1f}% | {r[1] * 1e3:+.2f} ms | {100 * r[2]:+.1f}% | {int(r[3])} of 40 | "
          f"{'met' if meets[fc] else 'missed'} |" for fc, r in zip(CUTOFFS, rec)],
        "",
        "## Verdict",
        "",
        f"The default, {DEFAULT_LOWPASS_HZ:g} Hz, {'meets' if meets[DEFAULT_LOWPASS_HZ] else 'misses'} every "
        f"recovery goal (the cutoffs that meet them all: "
        f"{', '.join(f'{fc:g}' for fc in passing) or 'none'} Hz), and lies "
        f"{'above' if above_winter else 'below'} every trial's Winter cutoff "
        f"({', '.join(f'{fc:.0f}' for fc in winter_fc)} Hz), so it removes "
        f"{'no more than' if above_winter else 'more than'} the noise band the residual analysis finds. "
        f"At {DEFAULT_LOWPASS_HZ:g} Hz the recovered peak is {100 * rec[i_def, 0]:+.1f}%, its time "
        f"{rec[i_def, 1] * 1e3:+.2f} ms and the max loading rate {100 * rec[i_def, 2]:+.1f}% off the model's.",
    ]
    (HERE / "lowpass_cutoff.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines[-1:]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
