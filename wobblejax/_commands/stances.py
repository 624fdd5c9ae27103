"""``wobblejax stances``: the full stances of a force-plate file, their metrics and ensemble."""

from __future__ import annotations

import csv
import sys

import numpy as np

from .._names import BW_KEYS, GRAVITY, METRIC_KEYS, STANCE_RATE_KEYS
from ._common import atomic_path, inputs_record, print_json
from ._forceplate_args import add_reader_arguments, lowpass_inputs, read_stances

NAME = "stances"
HELP = "find the stances of a force-plate file (touchdown, toe-off, metrics, ensemble mean +- SD)"
CSV_KEYS = ("touchdown_s", "toe_off_s", "contact_time_s") + tuple(
    k for k in METRIC_KEYS.values() if k != "contact_time_s"
) + STANCE_RATE_KEYS


def add_arguments(parser) -> None:
    parser.add_argument("file", help="force-plate file: delimited text (tab, comma, whitespace), .mot/.sto, CSV, C3D")
    add_reader_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print {stances: [...], ensemble: {...}} as JSON")
    parser.add_argument("--csv", metavar="PATH", help="write one row per stance")
    parser.add_argument("--plot", metavar="PNG", help="write the stances and their ensemble (absolute, normalised)")


def write_csv(result, path) -> None:
    """One row per stance: SI columns, then the body-weight columns (``BW_KEYS``) where a body weight is known,
    and the filter the metrics were read after (``lowpass_hz``, empty for raw samples; ``lowpass_order``)."""
    bw = result.bw_N
    keys = CSV_KEYS + (tuple(BW_KEYS.values()) if np.isfinite(bw) else ())
    cutoff = "" if result.lowpass_hz is None else f"{result.lowpass_hz:g}"
    order = "" if result.lowpass_order is None else str(result.lowpass_order)
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(("stance",) + keys + ("lowpass_hz", "lowpass_order"))
        for s in result:
            d = s.to_dict(bw)
            writer.writerow([s.index + 1] + [f"{d[k]:.6g}" for k in keys] + [cutoff, order])


def run(args) -> int:
    result = read_stances(args)
    if args.csv:
        write_csv(result, args.csv)
    if args.plot:
        from .._plot import save_figure
        from .._plot.stances import plot_stances

        save_figure(plot_stances(result), args.plot)
    if args.json:
        from .._names import METRIC_UNITS

        units = {METRIC_KEYS[m]: METRIC_UNITS[m] for m in METRIC_KEYS}
        units.update(touchdown_s="s", toe_off_s="s", body_weight_N="N", normalised_by_N="N", time_s="s", mean_N="N",
                     sd_N="N", fraction="of the stance's contact time", impact_peak_BW="BW", active_peak_BW="BW",
                     loading_rate_BW_per_s="BW/s", max_loading_rate_BW_per_s="BW/s",
                     loading_rate_20_80_N_per_s="N/s", early_loading_rate_N_per_s="N/s",
                     loading_rate_20_80_BW_per_s="BW/s", early_loading_rate_BW_per_s="BW/s",
                     lowpass_hz="Hz")  # fmt: skip
        inputs = {"file": str(args.file), "rate__Hz": args.rate, "vertical": args.vertical, "time": args.time,
                  "unit": args.unit, "mass__kg": args.mass, "plate": args.plate, "threshold__N": args.threshold,
                  "release__N": args.release if args.release is not None else args.threshold,
                  **lowpass_inputs(args)}  # fmt: skip
        print_json({**result.to_dict(), "units": units, "inputs": inputs_record(**inputs)})
    else:
        summary = result.summary()
        print(f"{len(result)} full stances, {len(result.dropped)} cut off and dropped; threshold "
              f"{result.threshold:g} N, release {result.release:g} N; metrics of the {result.filter['kind']}; "
              f"an impact peak in {summary['n_with_impact_peak']} of {len(result)}")  # fmt: skip
        rows = [("contact time", "contact_time_s", 1e3, "ms"), ("impact peak", "impact_peak_N", 1, "N"),
                ("impact time", "impact_time_s", 1e3, "ms"), ("active peak", "active_peak_N", 1, "N"),
                ("active time", "active_time_s", 1e3, "ms"),
                ("loading rate (peak / time)", "loading_rate_N_per_s", 1e-3, "kN/s"),
                ("loading rate (average 20-80%)", "loading_rate_20_80_N_per_s", 1e-3, "kN/s"),
                ("loading rate (max, 20-80%)", "max_loading_rate_N_per_s", 1e-3, "kN/s"),
                ("loading rate (early, 13%)", "early_loading_rate_N_per_s", 1e-3, "kN/s")]  # fmt: skip
        if np.isfinite(result.bw_N):
            rows += [("impact peak", "impact_peak_BW", 1, "BW"), ("active peak", "active_peak_BW", 1, "BW"),
                     ("loading rate (peak / time)", "loading_rate_BW_per_s", 1, "BW/s"),
                     ("loading rate (average 20-80%)", "loading_rate_20_80_BW_per_s", 1, "BW/s"),
                     ("loading rate (max, 20-80%)", "max_loading_rate_BW_per_s", 1, "BW/s"),
                     ("loading rate (early, 13%)", "early_loading_rate_BW_per_s", 1, "BW/s")]  # fmt: skip
        print(f"{'':30s} {'mean':>9s} {'SD':>8s} {'min':>9s} {'max':>9s}")
        for label, key, scale, unit in rows:
            s = summary[key]
            if s["n"] == 0:
                print(f"{label:30s} n/a")
                continue
            sd = s["sd"] * scale if s["sd"] is not None else np.nan
            lo, hi = s["min"] * scale, s["max"] * scale
            digits = 2 if unit == "BW" else 1
            cells = " ".join(f"{x:{w}.{digits}f}" for x, w in ((s["mean"] * scale, 9), (sd, 8), (lo, 9), (hi, 9)))
            print(f"{label:30s} {cells} {unit} (n = {s['n']})")
        if np.isfinite(result.body_weight_N):
            bw = result.body_weight_N
            print(f"body weight from whole strides: {bw:.1f} N ({bw / GRAVITY:.1f} kg)")
        if np.isfinite(result.bw_N):
            print(f"BW = {result.bw_N:.1f} N ({result.bw_source})")
    for warning in result.warnings:
        print(f"wobblejax stances: warning: {warning}", file=sys.stderr)
    return 0
