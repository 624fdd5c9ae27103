"""The command line end to end: simulate's outputs and the whole `reproduce` report."""

import csv
import json
import math
import os
import stat
import subprocess
import sys

import numpy as np
import pytest
import reference as ref

import wobblejax as wj
from wobblejax.cli import main


def test_simulate_writes_trace_and_plot(tmp_path, capsys):
    trace, plot = tmp_path / "trace.csv", tmp_path / "grf.png"
    assert main(["simulate", "--shoe", "soft", "--v0", "0.8", "--csv", str(trace), "--plot", str(plot)]) == 0
    out = capsys.readouterr().out
    assert "impact peak" in out and "no take-off" in out
    with open(trace) as fh:
        rows = list(csv.reader(fh))
    assert rows[0][:3] == ["time_s", "grf_N", "x1_m"] and len(rows) == 2502
    data = np.array(rows[1:], float)
    ts, grf, *_ = ref.solve(shoe=ref.SOFT, v0=0.8)
    np.testing.assert_allclose(data[:, 1], grf, atol=1e-4 * grf.max())
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary files left
    # finished outputs get the umask's usual mode, not the 0o600 of the temporary file they were
    assert stat.S_IMODE(trace.stat().st_mode) == stat.S_IMODE(plot.stat().st_mode) == 0o666 & ~_umask()


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_set_changes_body_and_shoe(capsys):
    assert main(["simulate", "--json", "--set", "k1=7000", "--set", "b=1.4"]) == 0
    got = json.loads(capsys.readouterr().out)
    expected = wj.metrics(wj.simulate(wj.Body(k1=7000.0), wj.replace(wj.Shoe.hard(), b=1.4)))
    assert got["impact_peak_N"] == pytest.approx(float(expected.impact_peak), rel=1e-12)


@pytest.mark.slow
def test_reproduce_writes_the_whole_report(tmp_path, capsys):
    out = tmp_path / "report"
    assert main(["reproduce", "--out", str(out)]) == 0
    names = {p.name for p in out.iterdir()}
    panels = {"fig2a", "fig2b", "fig2c", "fig3a", "fig3b", "fig3c", "fig3d", "fig3e", "fig3f"}
    assert names == {"report.md"} | {f"{p}.png" for p in panels}
    assert stat.S_IMODE(out.stat().st_mode) == 0o777 & ~_umask()  # not mkdtemp's 0o700
    text = (out / "report.md").read_text()
    for number in ("1353 N", "23 ms", "222 N", "161 to 172 N", "86 N", "126 N", "5 N", "no effect", "8 N",
                   "380 ms", "hard > soft"):  # fmt: skip
        assert number in text, number
    # the model's own figure for the headline claim is the simulator's
    peak = float(wj.metrics(wj.simulate(wj.Body(), wj.Shoe.hard())).impact_peak)
    assert f"| 1353 N | {peak:.0f} N |" in text
    assert "wrote" in capsys.readouterr().out


def test_reproduce_failure_leaves_nothing(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    rc = subprocess.run([sys.executable, "-m", "wobblejax.cli", "reproduce", "--out", str(blocker / "r")],
                        capture_output=True, text=True)  # fmt: skip
    assert rc.returncode != 0 and "Traceback" not in rc.stderr
    assert len(rc.stderr.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_reproduce_refuses_a_folder_that_is_not_a_report(tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "data.csv").write_text("precious")
    assert main(["reproduce", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "not a wobblejax report (data.csv)" in err and len(err.strip().splitlines()) == 1
    assert (out / "data.csv").read_text() == "precious"


# ------------------------------------------------------------------ progress, tables and figures (issue 14)
from wobblejax import _progress  # noqa: E402
from wobblejax import _reproduce as rep  # noqa: E402
from wobblejax._commands._common import aligned_rows  # noqa: E402
from wobblejax._plot import paper  # noqa: E402


def test_progress_line_shows_each_start_on_stderr(capsys):
    with _progress.waiting("wobblejax fit-shoe: fitting", delay=0) as line:
        for k in (1, 2, 3):
            line.steps("start")(k, 3)
    err = capsys.readouterr().err
    for k in (1, 2, 3):
        assert f"wobblejax fit-shoe: fitting, start {k} of 3" in err
    with _progress.waiting("quiet", enabled=False, delay=0) as line:  # --no-progress
        line.note("start 1 of 1")
    assert capsys.readouterr().err == ""


def test_aligned_rows_share_one_decimal_point_column():
    rows = [("peak force", 1234.56, 1, "N"), ("energy", 0.51234, 4, "J"), ("gone", math.nan, 2, "ms")]
    lines = aligned_rows(rows)
    assert len({line.index(".") for line in lines[:2]}) == 1
    assert "1234.6 " in lines[0] and "0.5123" in lines[1] and lines[2].endswith("n/a")  # no unit without a value
    assert lines[0].index("N") == lines[1].index("J")  # the units in one column


def test_reproduce_console_table_is_aligned():
    claims = [rep.Claim("Impact peak", "1353 N", "910 N", False),
              rep.Claim("GRF vs m3, stiffness (Fig. 2b)", "two regions", "263 then 10 kN/m", True)]  # fmt: skip
    header, first, second = rep.claims_console(claims).splitlines()
    assert first.startswith("DIFF") and second.startswith("ok")
    assert header.index("paper") == first.index("1353 N") == second.index("two regions")
    assert header.index("model") == first.index("910 N") == second.index("263 then")


@pytest.fixture(scope="module")
def small_results():
    """Fig. 2's runs and a two-member Fig. 3c family (the paper's rounded 1.03 and 2.04)."""
    hard, soft = wj.simulate(wj.Body(), wj.Shoe.hard()), wj.simulate(wj.Body(), wj.Shoe.soft())
    fam = rep.run_family("r_lm", rep.SWEEPS["fig3c"][1], [1.03, 2.04], wj.Shoe.hard())
    return rep.Results(hard, soft, hard, {"fig3c": fam}, rep.loading_stiffness(hard))


def _points_under_legend(fig) -> int:
    """How many plotted points (curve samples, markers) lie under the legend's box."""
    fig.canvas.draw()
    ax = fig.axes[0]
    box = ax.get_legend().get_window_extent()
    count = 0
    for line in ax.lines:
        xy = ax.transData.transform(np.column_stack([np.asarray(v, float) for v in line.get_data()]))
        count += int(np.sum((xy[:, 0] >= box.x0) & (xy[:, 0] <= box.x1) & (xy[:, 1] >= box.y0) & (xy[:, 1] <= box.y1)))
    return count


def test_fig2a_marks_the_paper_and_keys_the_markers_in_a_clear_legend(small_results):
    fig = paper.figure_2a(small_results)
    ax = fig.axes[0]
    stars = [line for line in ax.lines if line.get_marker() == "*"]
    assert len(stars) == 1 and "1353 N" in stars[0].get_label()
    assert (float(stars[0].get_xdata()[0]), float(stars[0].get_ydata()[0])) == (23.0, 1353.0)  # ms, N
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert {"soft shoe", "hard shoe", "impact peak", "active peak"} <= set(labels)
    assert _points_under_legend(fig) == 0


def test_family_holds_table1_at_the_exact_ratio_and_marks_it(small_results):
    fam = small_results.families["fig3c"]
    assert fam.values[0] == 6.15 / 6.0 and fam.printed == [1.03, 2.04] and fam.table1 == 0
    table1 = wj.metrics(small_results.hard)
    assert float(fam.metrics[0].impact_peak) == pytest.approx(float(table1.impact_peak), rel=1e-9)
    fig = paper.figure_family("fig3c", fam)
    ax = fig.axes[0]
    curves = [line for line in ax.lines if len(line.get_xdata()) > 10]
    thickest = max(curves, key=lambda line: line.get_linewidth())
    assert thickest.get_label() == "1.025 (Table 1; printed 1.03)"
    assert sum(line.get_linewidth() == thickest.get_linewidth() for line in curves) == 1
    assert "m1 + m2 = 12.15 kg held constant" in ax.get_title()
    assert _points_under_legend(fig) == 0


@pytest.mark.slow
def test_fig2b_draws_the_loading_phase_and_lines_that_follow_the_curve(small_results):
    run = small_results.hard
    m = wj.metrics(run)
    ts, f, x3 = np.asarray(run.ts), np.asarray(run.grf), np.asarray(run.states[:, 2])
    fig = paper.figure_2b(small_results)
    curve = fig.axes[0].lines[0]
    x_end = float(np.interp(float(m.active_time), ts, x3)) * 1e3  # mm
    assert float(curve.get_xdata()[-1]) == pytest.approx(x_end, abs=0.05)  # ends at the active peak
    assert float(np.max(curve.get_ydata())) == pytest.approx(float(m.active_peak), abs=1.0)
    loading = ts <= float(m.active_time)
    (k1, b1, lo1, hi1), (k2, b2, lo2, hi2) = small_results.stiffness
    assert hi1 <= float(np.interp(float(m.impact_time), ts, x3)) < lo2 < hi2 <= x_end / 1e3
    for slope, intercept, lo, hi in small_results.stiffness:
        part = loading & (x3 >= lo) & (x3 <= hi)
        assert part.sum() > 10
        assert np.max(np.abs(f[part] - (slope * x3[part] + intercept))) < 0.02 * float(m.active_peak)
    assert k1 > 2 * k2 > 0


def test_sweep_figure_names_its_model_and_csv_keeps_typed_values(tmp_path):
    from wobblejax._names import METRIC_KEYS
    from wobblejax._results import FLAG_NAMES
    from wobblejax._sweep import SweepResult

    grid = {"v0": np.linspace(0.2, 1.0, 5)}  # 0.6000000000000001 in the middle
    columns = {n: np.linspace(500.0, 900.0, 5) for n in METRIC_KEYS}
    columns.update({n: np.ones(5, bool) for n in FLAG_NAMES}, status=np.zeros(5, int), num_steps=np.ones(5, int))
    shoe = wj.replace(wj.Shoe.soft(), b=1.4)
    result = SweepResult(columns, grid, (wj.Body(k1=7000.0), shoe, 0.6, 0.25, 2.0))
    fig = result.plot()
    title = fig._suptitle.get_text()
    assert "k1 = 7000 N/m" in title and "soft shoe (Table 2) with b = 1.4" in title
    result.to_csv(tmp_path / "s.csv")
    with open(tmp_path / "s.csv") as fh:
        rows = list(csv.reader(fh))
    assert [row[0] for row in rows[1:]] == ["0.2", "0.4", "0.6", "0.8", "1.0"]


def test_tornado_names_owners_and_flags_the_exponents():
    from wobblejax._names import PARAMETERS
    from wobblejax._plot.sensitivity import plot_tornado
    from wobblejax._sensitivity import SensitivityTable

    body, shoe = wj.Body(), wj.Shoe.hard()
    at = {p: float(getattr(body if p in body.FIELDS else shoe, p)) if p != "v0" else 0.6 for p in PARAMETERS}
    derivatives = {"impact_peak": {p: (k + 1) * 910.0 / at[p] / len(at) for k, p in enumerate(PARAMETERS)}}
    fig = plot_tornado(SensitivityTable({"impact_peak": 910.0}, derivatives, at))
    labels = {t.get_text() for t in fig.axes[0].get_yticklabels()}
    assert {"body c1", "body c2", "shoe c", "shoe a", "shoe b*", "shoe d*", "shoe e*", "v0"} <= labels
    assert "unit of x1" in fig._suptitle.get_text()


def test_fit_body_plot_keeps_the_data_above_the_fitted_line():
    from types import SimpleNamespace

    from wobblejax._plot.fits import plot_fit

    ts = np.linspace(0.0, 0.05, 51)
    fit = SimpleNamespace(ts=ts, grf=1e3 * np.sin(20 * ts), model_grf=1e3 * np.sin(20 * ts) + 1.0, rmse=1.0,
                          result=SimpleNamespace(converged=True, reason="converged"))  # fmt: skip
    fig = plot_fit(fit, "fit-body f.csv\nk1 = 6000 N/m")
    lines = {line.get_label(): line for line in fig.axes[0].lines}
    data, model = lines["measured"], next(v for k, v in lines.items() if k.startswith("fitted model"))
    assert data.get_zorder() > model.get_zorder() and data.get_color() != model.get_color()


def test_stances_json_carries_inputs_and_units(capsys):
    argv = ["stances", str(wj.example_trial()), "--rate", "300", "--vertical", "Fy", "--mass", "69", "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["inputs"]["rate"] == 300 and out["inputs"]["units"]["rate"] == "Hz" and out["inputs"]["mass"] == 69
    assert out["inputs"]["threshold"] == 20.0 and out["inputs"]["version"]
    assert out["units"]["impact_peak_N"] == "N" and out["units"]["max_loading_rate_N_per_s"] == "N/s"


@pytest.mark.slow
def test_the_console_script_flushes_its_whole_output_before_it_ends(tmp_path):
    """The console script ends with ``os._exit`` (no teardown of JAX's programs): its stdout, piped,
    still arrives whole, with the command's exit code, and its figure is on disk."""
    done = subprocess.run([sys.executable, "-m", "wobblejax.cli", "simulate", "--t1", "0.05", "--json", "--plot",
                           str(tmp_path / "g.png")], capture_output=True, text=True, timeout=600)  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    out = json.loads(done.stdout)
    assert out["impact_peak_N"] > 0 and out["inputs"]["t1"] == 0.05
    assert (tmp_path / "g.png").stat().st_size > 10_000


def test_fig2b_shows_its_first_fitted_region_and_keeps_its_lines_in_the_axes(small_results):
    """Issue 33 item 16: the touchdown region (about 2 mm of 90) is drawn in a zoomed inset where it
    spans a good part of the width, and every fitted line ends inside the axes."""
    fig = paper.figure_2b(small_results)
    ax = fig.axes[0]
    (inset,) = ax.child_axes
    (k1, b1, lo1, hi1), _ = small_results.stiffness
    x0, x1 = inset.get_xlim()
    assert x0 <= 1e3 * lo1 and (1e3 * (hi1 - lo1)) / (x1 - x0) > 0.25
    top = ax.get_ylim()[1]
    fitted = [line for line in ax.lines if line.get_linestyle() in ("--", ":")]
    assert len(fitted) == 2 and all(float(np.max(line.get_ydata())) <= top for line in fitted)
