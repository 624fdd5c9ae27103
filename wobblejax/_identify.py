"""``wobblejax identify``: a runner identified from a force-plate file, as report.md and figures.

Reads the file (:func:`wobblejax.read_force_plate`), finds the stances (:func:`wobblejax.stances`),
fits the body to them (:func:`wobblejax._fit_stances.fit_stances`) and writes, atomically (a failed
run leaves no half report): the stances and their ensemble, Table 1 scaled to the runner against
the fitted model over the ensemble, the parameters with 95% intervals and identifiability, and what
the model cannot follow. Every sentence that states a result is computed from the numbers.
"""

from __future__ import annotations

import datetime
import math
from pathlib import Path

import numpy as np

from . import _fit_stances  # called as _fit_stances.fit_stances: the one fit fit-body runs
from ._atomic import check_report_folder, report_folder
from ._fit import bound_words, parse_transform
from ._forceplate import read_force_plate
from ._lowpass import DEFAULT_LOWPASS_HZ
from ._names import FIT_UNITS as UNITS
from ._params import GRAVITY
from ._plot import save_figure
from ._plot.fits import plot_fitted_ensemble, plot_stance_fit
from ._plot.stances import plot_stances
from ._progress import waiting
from ._simulate import simulate
from ._stances import stances
from .models import DEFAULT, get_model

#: The files of an identify report (a rerun into the folder replaces them whole).
REPORT_FILES = ("report.md", "stances.png", "fit.png", "ensemble.png")
R2_GOAL, PEAK_GOAL, TIME_GOAL = 0.95, 0.05, 0.003  # the goals: R^2, impact peak (rel), time (s)


def is_report_file(name: str) -> bool:
    """A file of an identify report (``REPORT_FILES``)."""
    return name in REPORT_FILES


def _model_curve(body, shoe, area, v0, dt, t, model=None):
    run = simulate(body, shoe, v0=float(v0), area=area, t1=float(np.ceil((t[-1] + dt + 0.01) * 1e3) / 1e3),
                   model=model)  # fmt: skip
    return np.interp(t + dt, np.asarray(run.ts), np.asarray(run.grf))


def _figures(found, fit, table_body, shoe, out: Path, name: str) -> dict:
    """The report's three figures in ``out`` (``name``: the trial file's base name, for the titles);
    returns their files and the ensemble comparison the text reads."""

    files = {"stances": "stances.png", "fit": "fit.png", "ensemble": "ensemble.png"}
    save_figure(plot_stances(found, f"{len(found)} stances (threshold {found.threshold:g} N)"), out / files["stances"])
    save_figure(plot_stance_fit(fit, f"identify {name}: {len(fit.stances_used)} stances fitted"), out / files["fit"])
    t, mean, sd, _ = found.ensemble_curves()
    end = float(np.nanmean(found.metric("active_time_s")))
    keep = t <= end
    t, mean, sd = t[keep], mean[keep], sd[keep]
    v0, dt = float(np.mean(fit.v0)), float(np.mean(fit.dt))
    fitted = _model_curve(fit.body, fit.shoe, fit.area, v0, dt, t, fit.model_spec)
    table = _model_curve(table_body, shoe, fit.area, v0, dt, t, fit.model_spec)
    fig = plot_fitted_ensemble(t, mean, sd, {"Table 1 scaled to the runner": table, "fitted model": fitted},
                               f"touchdown to the active peak; mean v0 {v0:.2f} m/s, offset {dt * 1e3:.1f} ms")
    save_figure(fig, out / files["ensemble"])
    r2 = lambda m: 1 - float(np.sum((m - mean) ** 2) / np.sum((mean - mean.mean()) ** 2))  # noqa: E731
    summary = found.summary()
    impact_all = {"n": summary["impact_peak_N"]["n"], "mean": summary["impact_peak_N"]["mean"],
                  "time": summary["impact_time_s"]["mean"]}  # fmt: skip
    return {"files": files, "r2_ensemble": r2(fitted), "r2_table": r2(table), "t": t, "mean": mean, "fitted": fitted,
            "impact_all": impact_all, "impact_per_stance": found.metric("impact_peak_N"),
            "filter": found.filter["kind"]}  # fmt: skip


def _cannot_follow(ens) -> list[str]:
    """Where the fitted model departs most from the measured ensemble mean, in words from the numbers."""
    t, mean, model = ens["t"], ens["mean"], ens["fitted"]
    gap = model - mean
    early = t <= 0.5 * t[-1]
    i_hi = int(np.argmax(np.where(early, gap, -np.inf)))
    i_lo = int(np.argmin(gap))
    out = []
    if gap[i_hi] > 0:
        j = int(np.searchsorted(t, 0.010))
        rate_data, rate_model = (mean[j] - mean[0]) / t[j] / 1e3, (model[j] - model[0]) / t[j] / 1e3
        out.append(f"the early rise: at {t[i_hi] * 1e3:.0f} ms the model is {gap[i_hi]:.0f} N above the measured "
                   f"mean ({model[i_hi]:.0f} against {mean[i_hi]:.0f} N); over the first {t[j] * 1e3:.0f} ms the "
                   f"measured force rises {rate_data:.0f} N/ms, the model {rate_model:.0f} N/ms")  # fmt: skip
    if gap[i_lo] < 0:
        out.append(f"the largest shortfall: {-gap[i_lo]:.0f} N at {t[i_lo] * 1e3:.0f} ms "
                   f"({model[i_lo]:.0f} against {mean[i_lo]:.0f} N)")  # fmt: skip
    return out


def _mean_sd(summary: dict, scale: float, unit: str, digits: int = 0) -> str:
    """``254 +- 6 ms`` from a ``Stances.summary()`` entry (SI values times ``scale``); one stance has no SD."""
    mean = f"{summary['mean'] * scale:.{digits}f}"
    if summary["sd"] is None:
        return f"{mean} {unit} (one stance: no SD)"
    return f"{mean} +- {summary['sd'] * scale:.{digits}f} {unit}"


def _stance_list(picks) -> str:
    """1-based stance numbers, as a reader counts them: ``1, 10, 19`` (the first 12, then how many more)."""
    shown = ", ".join(str(k + 1) for k in picks[:12])
    return shown + (f" and {len(picks) - 12} more" if len(picks) > 12 else "")


def _opening(path, found, fit, mass: float) -> str:
    """The report's first paragraph: the trial, its stances, the body mass and what was fitted, from the numbers."""
    summary = found.summary()
    bw = found.body_weight_N
    weight = (f"body weight from whole strides {bw / GRAVITY:.1f} kg" if math.isfinite(bw)
              else "no body weight from whole strides: fewer than 3 stances")  # fmt: skip
    n, plural = len(fit.stances_used), "s" if len(found) != 1 else ""
    return (
        f"Generated {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC by `wobblejax identify` from "
        f"`{path}`: {len(found)} full stance{plural} ({len(found.dropped)} cut off and dropped), contact time "
        f"{_mean_sd(summary['contact_time_s'], 1e3, 'ms')} at {found.threshold:g} N; impact peaks and loading rates "
        f"read after the {found.filter['kind']} (an impact peak in {summary['n_with_impact_peak']} of {len(found)}); "
        f"body mass {mass:.1f} kg "
        f"({weight}). Fitted: {n} stance{'s' if n != 1 else ''} (numbers {_stance_list(fit.stances_used)} of "
        f"{len(found)}), each from touchdown to its active peak, free {', '.join(fit.names)} shared, v0 and "
        f"touchdown offset per stance; {fit.screened} candidates screened by the whole curve (a global search), "
        f"the best polished; {fit.result.iterations} iterations ({fit.result.reason})."
    )


def _impact_source(fit, ens) -> str:
    """Which impact peak the verdict measures against, beside the one ``wobblejax stances`` reports."""
    every = ens["impact_all"]
    seen = [k for k in fit.stances_used if math.isfinite(_measured_peak(ens, k))]
    return (f" The measured peak is the mean of the {len(seen)} of the {len(fit.stances_used)} fitted stances that "
            f"have one (numbers {_stance_list(seen)}), after the {ens['filter']}, its time since first contact (the "
            f"threshold crossing plus each stance's fitted offset); `wobblejax stances` reports the {every['n']} "
            f"stances of the trial that have one, from the threshold crossing: {every['mean']:.0f} N at "
            f"{every['time'] * 1e3:.1f} ms.")  # fmt: skip


def _measured_peak(ens, k: int) -> float:
    """The measured impact peak (N) of stance k (0-based; NaN where it has none)."""
    return float(ens["impact_per_stance"][k])


def _verdict(fit, ens) -> list[str]:
    imp = fit.impact
    lines = []
    meets = fit.r2 >= R2_GOAL and float(fit.r2_per_stance.min()) >= R2_GOAL
    lines.append(f"- R^2 over touchdown to the active peak: {fit.r2:.3f} pooled, {ens['r2_ensemble']:.3f} on the "
                 f"ensemble mean, {fit.r2_per_stance.min():.3f} to {fit.r2_per_stance.max():.3f} per stance: "
                 f"{'meets' if meets else 'misses'} the goal of {R2_GOAL} on every stance.")  # fmt: skip
    if imp["measured_peak_N"] is None:
        has = "has one" if imp["model_peak_N"] is not None else "has none either"
        lines.append(f"- The measured stances have no impact peak (a first local maximum within 50 ms that stands "
                     f"out of the filtered force); the fitted model {has}.")  # fmt: skip
    elif imp["model_peak_N"] is None:
        lines.append(f"- The measured impact peak ({imp['measured_peak_N']:.0f} N at "
                     f"{imp['measured_time_s'] * 1e3:.1f} ms after first contact) has no counterpart: the fitted "
                     "model rises to the active peak without a distinct impact peak, so it follows the mean "
                     "rise but not the impact transient." + _impact_source(fit, ens))  # fmt: skip
    else:
        ok = abs(imp["peak_error_rel"]) <= PEAK_GOAL and abs(imp["time_error_s"]) <= TIME_GOAL
        lines.append(f"- Impact peak: model {imp['model_peak_N']:.0f} N at {imp['model_time_s'] * 1e3:.1f} ms against "
                     f"{imp['measured_peak_N']:.0f} N at {imp['measured_time_s'] * 1e3:.1f} ms measured "
                     f"({100 * imp['peak_error_rel']:+.1f}%, {imp['time_error_s'] * 1e3:+.1f} ms): "
                     f"{'within' if ok else 'outside'} the goal of 5% and 3 ms."
                     + _impact_source(fit, ens))  # fmt: skip
    pinned = [n for n in fit.names if n not in fit.poorly_determined]
    lines.append(f"- Pinned down (95% interval within a factor 2): {', '.join(pinned) or 'none'}; not pinned "
                 f"down: {', '.join(fit.poorly_determined) or 'none'}.")  # fmt: skip
    lines.append(f"- Table 1 scaled to the runner, with the fitted touchdown velocities, explains the ensemble "
                 f"mean with R^2 {ens['r2_table']:.3f}.")  # fmt: skip
    for n, side in getattr(fit, "at_bound", {}).items():  # a StanceFit's; {} for a record without one
        lines.append(f"- {bound_sentence(n, side, fit.values[n], fit.result.transforms[n])}")
    if not fit.result.converged:
        lines.append(f"- The fit loop stopped on '{fit.result.reason}', not on a convergence test.")
    return lines


def bound_sentence(name: str, side: str, value: float, transform: str) -> str:
    """``"c ran to its lower bound (0; fitted 3.6e-17): ..."``: a parameter the fit held at a bound of its
    transform (``FitResult.at_bound``), in words, for the reports and the command line."""

    where = bound_words(parse_transform(transform), side)
    return (f"{name} ran to its {side} bound ({where}; fitted {value:.3g}): the data cannot tell it from the "
            "bound, so its value is only a side of the interval")  # fmt: skip


def identify(path, out, *, rate=None, vertical=None, unit="N", mass=None, threshold=20.0, release=None,
             time_column=None, plate=1, which=10, free=None,
             screen=2048, starts=3, window="active", lowpass=DEFAULT_LOWPASS_HZ, progress=None,
             wait=None, model=None):  # fmt: skip
    """Identify a runner from a force-plate file and write ``out``/report.md with figures.

    ``rate``, ``vertical``, ``time_column``, ``unit``, ``plate``: as :func:`wobblejax.read_force_plate`
    (its ``time``); ``threshold``, ``release``, ``mass``: as :func:`wobblejax.stances`.
    ``which``: the stances fitted (a count spread over the trial, ``"all"`` or 0-based indices);
    ``lowpass``: the cutoff (Hz) of the zero-lag low-pass the measured impact peaks and loading rates
    are read after (None: raw samples; the fit itself fits the raw samples).
    ``progress(message)`` is told each phase's end; ``wait(what)``, a context manager yielding a
    :class:`wobblejax._progress.Line` (the command's ``busy``), shows the long phases while they run
    (the fit, with the start it is at; the figures). ``model``: the model fitted (``wobblejax.models``;
    default Liu & Nigg 2000, its default body scaled to the mass and its default free set). Returns
    ``(out, fit)``.
    """

    say = progress or (lambda message: None)
    wait = wait or (lambda what: waiting(what, enabled=False))
    out = Path(out)
    check_report_folder(out, is_report_file)
    trace = read_force_plate(path, rate=rate, vertical=vertical, time=time_column, unit=unit, body_mass=mass,
                             plate=plate)  # fmt: skip
    found = stances(trace, threshold=threshold, release=release, mass=mass, lowpass=lowpass)
    say(f"{len(found)} stances")
    if mass is None and not math.isfinite(found.body_weight_N):
        many = "s" if len(found) != 1 else ""
        raise ValueError(f"{path}: give the body mass (--mass KG): with {len(found)} stance{many} the body weight "
                         "cannot be read from whole strides")  # fmt: skip
    mass = mass if mass is not None else found.body_weight_N / GRAVITY

    model = DEFAULT if model is None else get_model(model)
    table_body = model.body_for_mass(mass)
    if model != DEFAULT:
        free = free or model.free_default()
    doing = f"screening {screen} candidates, then fitting" if screen else "fitting"
    with wait(f"{doing} (a first run also compiles)") as line:
        fit = _fit_stances.fit_stances(found, body=table_body, mass=mass, free=free or _fit_stances.DEFAULT_FREE,
                                       which=which, screen=screen, starts=starts, window=window,
                                       progress=line.steps("start"), model=model)  # fmt: skip
    say(f"fitted: R^2 {fit.r2:.3f}")
    with report_folder(out, is_report_file) as tmp:
        with wait("drawing the figures (the model over the ensemble: two more solves)"):
            ens = _figures(found, fit, table_body, fit.shoe, tmp, Path(path).name)
        files = ens["files"]
        rows = ["| parameter | fitted | 95% interval | Table 1 scaled | unit | pinned down |",
                "|---|---|---|---|---|---|"]  # fmt: skip
        for n in fit.names:
            lo, hi = fit.ci95[n]
            ref = getattr(table_body, n) if n in model.body_fields else getattr(model.default_shoe(), n, math.nan)
            interval = f"{lo:.4g} to {hi:.4g}" if math.isfinite(lo) and math.isfinite(hi) else "unbounded"
            rows.append(f"| {n} | {fit.values[n]:.4g} | {interval} | {float(ref):.4g} | {UNITS[n]} | "
                        f"{'no' if n in fit.poorly_determined else 'yes'} |")  # fmt: skip
        text = [
            "# A runner identified from their ground reaction force",
            "",
            _opening(path, found, fit, mass),
            "",
            "## Verdict",
            "",
            *_verdict(fit, ens),
            "",
            "## Stances",
            "",
            f"![stances]({files['stances']})",
            "",
            "## Table 1 scaled against the fitted model, over the ensemble",
            "",
            f"![ensemble]({files['ensemble']})",
            "",
            f"![fit]({files['fit']})",
            "",
            "## Parameters",
            "",
            *rows,
            "",
            f"RMSE {fit.rmse_N:.1f} N = {fit.rmse_BW:.3f} body weights; per-stance v0 {fit.v0.min():.2f} to "
            f"{fit.v0.max():.2f} m/s, touchdown offset {fit.dt.min() * 1e3:.2f} to {fit.dt.max() * 1e3:.2f} ms.",
            "",
            "## What the model cannot follow",
            "",
            *[f"- {note}" for note in _cannot_follow(ens) + fit.notes],
        ]
        (tmp / "report.md").write_text("\n".join(text) + "\n")
    return out, fit
