"""Issue 33, the items of this branch: each test fails on main at 6222579 and passes after."""

import os
import subprocess
import sys
import warnings

import numpy as np
import pytest

import wobblejax as wj
from wobblejax.cli import main

TRIAL = str(wj.example_trial())
READ = ["--rate", "300", "--vertical", "Fy", "--mass", "69"]


def _console(args, cwd, **env):
    """``wobblejax ARGS`` as the console script runs (``main(None)``), in a fresh process; ``env``
    changes the environment (None removes a variable)."""
    environ = {k: v for k, v in {**os.environ, **env}.items() if v is not None}
    return subprocess.run([sys.executable, "-m", "wobblejax.cli", *args], cwd=cwd, env=environ,
                          capture_output=True, text=True, timeout=300)  # fmt: skip


# --------------------------------------------------------------------------- 8: an unusable cache location


@pytest.mark.parametrize("where", ["file", "under /proc", "HOME empty"])
def test_an_unusable_cache_location_warns_once_and_the_command_still_answers(tmp_path, where):
    (tmp_path / "a-file").write_text("")
    env = {"file": {"WOBBLEJAX_CACHE_DIR": str(tmp_path / "a-file")},
           "under /proc": {"WOBBLEJAX_CACHE_DIR": "/proc/wobblejax-cache"},
           "HOME empty": {"WOBBLEJAX_CACHE_DIR": None, "HOME": ""}}[where]  # fmt: skip
    root_cache = os.path.exists("/.cache/wobblejax")  # absent on a clean machine: this run must not make it
    done = _console(["simulate", "--v0", "-1"], tmp_path, **env)
    lines = done.stderr.splitlines()
    assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr
    assert len(lines) == 2 and "warning: running without a compilation cache" in lines[0]
    assert "error: v0 must be finite" in lines[1]
    if where == "HOME empty":
        assert "HOME is empty" in lines[0] and os.path.exists("/.cache/wobblejax") == root_cache


def test_a_command_runs_without_a_cache(tmp_path):
    (tmp_path / "a-file").write_text("")
    done = _console(["stances", TRIAL, *READ, "--json"], tmp_path, WOBBLEJAX_CACHE_DIR=str(tmp_path / "a-file"))
    assert done.returncode == 0, done.stderr
    assert done.stderr.count("running without a compilation cache") == 1 and '"stances"' in done.stdout


# --------------------------------------------------------------------------- EQX_ON_ERROR=raise


def test_eqx_on_error_raise_is_not_called_unset(monkeypatch):
    from wobblejax import _programs

    monkeypatch.setenv("EQX_ON_ERROR", "raise")
    monkeypatch.setitem(_programs.EVENTS, "unstored", [])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        _programs._warn_unstorable("solve")
    text = str(caught[0].message)
    assert len(caught) == 1 and "unset" not in text and "EQX_ON_ERROR=raise" in text


# --------------------------------------------------------------------------- 7: identify on one stance


def _one_stance_file(tmp_path):
    from test_forceplate import _stance_train, _write

    t, f = _stance_train(1)
    return _write(tmp_path / "one.txt", ["time_s", "Fy"], zip(t, f))


class _FakeFit:
    """The fields of a StanceFit that the report reads, for one stance (no fit is run)."""

    names, values, ci95, poorly_determined = ("k1",), {"k1": 1e4}, {"k1": (5e3, 2e4)}, []
    r2, r2_per_stance, rmse_N, rmse_BW = 0.97, np.array([0.97]), 40.0, 0.06
    stances_used, screened, v0, dt, notes = [0], 16, np.array([1.0]), np.array([0.002]), []
    impact = {"measured_peak_N": None, "model_peak_N": None}
    shoe, area = wj.Shoe.hard(), 2.0

    class result:  # noqa: N801 - stands for a FitResult
        converged, reason, iterations = True, "converged", 5


def test_identifys_a_one_stance_file(tmp_path, monkeypatch):
    from wobblejax import _fit_stances, _identify

    path = _one_stance_file(tmp_path)
    ensemble = {"files": {"stances": "stances.png", "fit": "fit.png", "ensemble": "ensemble.png"},
                "r2_ensemble": 0.9, "r2_table": 0.5, "t": np.linspace(0, 0.1, 11), "mean": np.linspace(0, 1, 11),
                "fitted": np.linspace(0, 1, 11), "impact_all": {"n": 0, "mean": None, "time": None}}  # fmt: skip
    monkeypatch.setattr(_fit_stances, "fit_stances", lambda *a, **k: _FakeFit())
    monkeypatch.setattr(_identify, "_figures", lambda *a, **k: ensemble)
    out, _ = _identify.identify(path, tmp_path / "report", mass=69.0, which=1, screen=16)
    text = (out / "report.md").read_text()
    assert "1 full stance (0 cut off and dropped)" in text and "numbers 1 of 1" in text
    assert "(one stance: no SD)" in text and "fewer than 3 stances" in text and "nan" not in text


# --------------------------------------------------------------------------- 4, 13, 14: exit status and progress


def _fit_not_reached(*args, **kwargs):
    raise RuntimeError("bad input reached the fit")


_REFUSED = [(["--starts", "0"], "--starts must be >= 1, got 0"), (["--starts", "-1"], "--starts must be >= 1, got -1"),
            (["--screen", "-1"], "--screen must be >= 0 (0: no screen), got -1")]  # fmt: skip


@pytest.mark.parametrize("command, extra, message", [
    ("fit-body", ["--free", "bogus"], "--free: unknown parameter 'bogus' (known: m1, m2, m3, m4"),
    *[("fit-body", *case) for case in _REFUSED], *[("identify", *case) for case in _REFUSED],
])  # fmt: skip
def test_stance_fit_options_are_refused_before_the_fit(tmp_path, capsys, monkeypatch, command, extra, message):
    from wobblejax import _fit_stances

    monkeypatch.setattr(_fit_stances, "fit_stances", _fit_not_reached)
    stance_path = ["--stances", "2"] if command == "fit-body" else ["--out", str(tmp_path / "report")]
    assert main([command, TRIAL, *READ, *stance_path, *extra]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and not (tmp_path / "report").exists()


def test_identify_polishes_as_many_starts_as_fit_body_and_shows_its_out_default(monkeypatch, capsys):
    from wobblejax import _identify
    from wobblejax._commands import fit_body

    seen = {}

    def stop(*args, **kwargs):
        seen.update(kwargs)
        raise ValueError("stopped after the call")

    monkeypatch.setattr(_identify, "identify", stop)
    assert main(["identify", TRIAL, *READ]) == 2
    assert seen["starts"] == fit_body.DEFAULT_STARTS == 4 and seen["screen"] == 2048
    with pytest.raises(SystemExit):
        main(["identify", "--help"])
    assert "(wobblejax-identify)" in " ".join(capsys.readouterr().out.split())


def _fake_stance_fit(converged=True, interval=(5e3, 2e4), n=2):
    """What fit-body --json and identify read of a StanceFit: one shared k1 with ``interval`` and the
    nuisances v0_k, dt_k of ``n`` stances, each tightly determined."""
    from types import SimpleNamespace

    names = ("k1",) + tuple(f"{p}_{k + 1}" for p in ("v0", "dt") for k in range(n))
    ci95 = {"k1": interval, **{m: (0.9, 1.1) for m in names[1:]}}
    result = SimpleNamespace(names=names, ci95=ci95, identifiable=dict.fromkeys(names, True),
                             transforms=dict.fromkeys(names, "log"), converged=converged, iterations=60,
                             reason="converged" if converged else "maximum number of iterations reached")  # fmt: skip
    fit = _FakeFit()
    fit.result, fit.stances_used, fit.ci95 = result, list(range(n)), {"k1": interval}
    fit.r2_per_stance, fit.v0, fit.dt = np.full(n, 0.97), np.ones(n), np.full(n, 0.002)
    fit.poorly_determined = [] if interval[1] / interval[0] < 2 else ["k1"]
    fit.to_dict = lambda: {"k1": 1e4, "units": {}, "fixed": {}}
    return fit


def test_fit_body_stances_counts_only_the_shared_parameters_as_determined(monkeypatch, capsys):
    """Issue 33 item 4: k1 spans 1e-38 to 1e45 while every per-stance v0_k and dt_k is tight: nothing
    the user asked for is determined, so exit 1 and the reason on stderr."""
    from wobblejax import _fit_stances

    monkeypatch.setattr(_fit_stances, "fit_stances", lambda *a, **k: _fake_stance_fit(interval=(6.9e-38, 7.4e45)))
    assert main(["fit-body", TRIAL, *READ, "--stances", "2", "--json"]) == 1
    err = capsys.readouterr().err.splitlines()
    assert err[-1] == ("wobblejax fit-body: error: none of k1 is determined by these data (every 95% interval is "
                       "infinite or spans a factor over 1e+06); exit status 1")  # fmt: skip
    monkeypatch.setattr(_fit_stances, "fit_stances", lambda *a, **k: _fake_stance_fit())
    assert main(["fit-body", TRIAL, *READ, "--stances", "2", "--json"]) == 0


def test_every_fitting_command_exits_1_with_its_reason_when_not_converged(tmp_path, monkeypatch, capsys):
    """Issue 33 items 13, 14: identify runs the fit fit-body runs and exits as it does (1 with the reason
    on one stderr line when the fit stopped at its iteration limit, the report still written), and shows
    its fit while it runs, with the start it is at."""
    from wobblejax import _fit_stances, _identify, _progress

    ensemble = {"files": {"stances": "stances.png", "fit": "fit.png", "ensemble": "ensemble.png"},
                "r2_ensemble": 0.9, "r2_table": 0.5, "t": np.linspace(0, 0.1, 11), "mean": np.linspace(0, 1, 11),
                "fitted": np.linspace(0, 1, 11), "impact_all": {"n": 0, "mean": None, "time": None}}  # fmt: skip

    def fit(*args, progress=None, **kwargs):
        assert progress is not None, "identify shows no progress of its fit"
        progress(1, 4)
        return _fake_stance_fit(converged=False)

    monkeypatch.setattr(_fit_stances, "fit_stances", fit)
    monkeypatch.setattr(_identify, "_figures", lambda *a, **k: ensemble)
    monkeypatch.setattr(_progress, "DELAY", 0.0)
    for command, extra in (("fit-body", ["--stances", "2", "--json"]), ("identify", ["--out", str(tmp_path / "r")])):
        assert main([command, TRIAL, *READ, *extra]) == 1
        err = capsys.readouterr().err
        assert "start 1 of 4" in err
        line = [t for t in err.splitlines() if "error:" in t]
        assert len(line) == 1 and line[0].startswith(f"wobblejax {command}: error: the fit did not converge (its "
                                                     "best start stopped on 'maximum number of iterations reached'")
    assert (tmp_path / "r" / "report.md").exists()


# --------------------------------------------------------------------------- 10, 11, 12: output files and folders


@pytest.mark.parametrize("kind", ["fifo", "link to a fifo", "link to a device", "link to stdout"])
def test_a_special_file_given_as_an_output_is_refused_not_replaced(tmp_path, capsys, kind):
    """Every node lives in tmp_path (links point at /dev/null and /dev/stdout): on the old code, which
    replaced the node it was given, this test must not replace a real device."""
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    path = tmp_path / f"{kind.replace(' ', '-')}.csv"
    points_at = {"link to a fifo": fifo, "link to a device": "/dev/null", "link to stdout": "/dev/stdout"}
    if kind == "fifo":
        path = fifo
    else:
        path.symlink_to(points_at[kind])
    before = os.lstat(path)
    assert main(["stances", TRIAL, *READ, "--csv", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"cannot write {path}: it is a" in err and "give a file name" in err
    after = os.lstat(path)
    assert (after.st_mode, after.st_ino) == (before.st_mode, before.st_ino)  # the node itself, untouched


def test_a_link_to_a_regular_file_is_written_through(tmp_path):
    target = tmp_path / "real.csv"
    target.write_text("old\n")
    link = tmp_path / "link.csv"
    link.symlink_to(target)
    assert main(["stances", TRIAL, *READ, "--csv", str(link)]) == 0
    assert link.is_symlink() and target.read_text().startswith("stance,touchdown_s")


def test_a_commands_outputs_land_together_or_not_at_all(tmp_path, capsys, monkeypatch):
    """``--csv o/st.csv --plot /proc/st.png`` is refused before the work (exit 2, nothing written), and
    a failure while writing the second output leaves the first unwritten too."""
    import wobblejax._plot as plot

    csv_path = tmp_path / "st.csv"
    assert main(["stances", TRIAL, *READ, "--csv", str(csv_path), "--plot", "/proc/st.png"]) == 2
    assert "cannot write /proc/st.png" in capsys.readouterr().err and not csv_path.exists()

    def full_disk(fig, path, **kwargs):
        raise OSError("No space left on device")

    monkeypatch.setattr(plot, "save_figure", full_disk)
    assert main(["stances", TRIAL, *READ, "--csv", str(csv_path), "--plot", str(tmp_path / "st.png")]) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # neither file, no temporary file


def test_the_same_file_for_two_outputs_is_refused(tmp_path, capsys):
    path = str(tmp_path / "x.png")
    assert main(["stances", TRIAL, *READ, "--csv", path, "--plot", path]) == 2
    assert "--csv and --plot name the same file" in capsys.readouterr().err


def test_identify_reruns_into_its_own_folder_and_removes_a_killed_runs_leftover(tmp_path):
    """A second identify into its own report folder is accepted; a killed run's temporary folder
    (``.DIR.xxxxxxxx`` holding report files, no writer holding its lock) is removed by the next check;
    one in use, or holding anything else, is left alone."""
    import fcntl

    from wobblejax._atomic import check_report_folder
    from wobblejax._identify import is_report_file

    out = tmp_path / "runner8"
    out.mkdir()
    for name in ("report.md", "stances.png", "fit.png", "ensemble.png"):
        (out / name).write_text("x")
    stale, live, foreign = (tmp_path / f".runner8.{tag}" for tag in ("abcd1234", "live5678", "mine0000"))
    for folder in (stale, live, foreign):
        folder.mkdir()
        (folder / "fit.png").write_text("x")
    (stale / ".ensemble.png.q1w2e3r4.png").write_text("x")  # a figure cut off while it was written
    (foreign / "notes.txt").write_text("the user's")
    held = os.open(live, os.O_RDONLY)
    fcntl.flock(held, fcntl.LOCK_EX)
    try:
        check_report_folder(out, is_report_file)
    finally:
        os.close(held)
    assert not stale.exists() and live.exists() and (foreign / "notes.txt").exists()
    (out / "data.csv").write_text("x")
    with pytest.raises(ValueError, match=r"not a wobblejax report \(data.csv\)"):
        check_report_folder(out, is_report_file)


# --------------------------------------------------------------------------- 16: the fit figures


def _drawn_fit(n, converged=False):
    """A stance fit's curves (synthetic) as plot_stance_fit reads them; the model has no impact peak."""
    from types import SimpleNamespace

    ts = [np.arange(0.0, 0.1, 1 / 300) for _ in range(n)]
    grf = [1800 * np.sin(np.pi * t / 0.2) + 300 * np.exp(-(((t - 0.035) / 0.008) ** 2)) for t in ts]
    return SimpleNamespace(ts=ts, grf=grf, model=[1800 * np.sin(np.pi * t / 0.2) for t in ts],
                           stances_used=list(range(0, 8 * n, 8)), r2_per_stance=np.full(n, 0.96), r2=0.96,
                           rmse_N=100.0, rmse_BW=0.15, impact={"model_peak_N": None},
                           result=SimpleNamespace(converged=converged, reason="maximum number of iterations reached"))


@pytest.mark.parametrize("n, panels, second", [(3, 3, 9), (10, 10, 9), (81, 12, 57)])  # 81: every 7th or so
def test_a_stance_fit_figure_pairs_each_stance_with_its_model_and_says_what_went_wrong(n, panels, second):
    from wobblejax._plot.fits import plot_stance_fit

    fig = plot_stance_fit(_drawn_fit(n), "fit-body trial.txt: n stances")
    shown = [ax for ax in fig.axes if ax.get_visible()]
    assert len(shown) == panels  # one panel a stance: its dots and its own model line, nothing pooled
    assert all(len(ax.lines) == 2 for ax in shown) and shown[1].get_title().startswith(f"stance {second}: R^2")
    title = fig._suptitle.get_text()
    assert "NOT CONVERGED: the fit stopped on 'maximum number of iterations reached'" in title
    assert "NO IMPACT PEAK in the fitted model" in title and (n <= 12 or f"12 of the {n} stances shown" in title)
    (legend,) = fig.legends
    assert legend.get_frame_on() and [t.get_text() for t in legend.get_texts()] == [
        "measured samples of the stance", "its fitted model"]
    assert "NOT CONVERGED" not in plot_stance_fit(_drawn_fit(n, converged=True), "t")._suptitle.get_text()


def test_fit_body_plot_is_titled_with_the_files_base_name(tmp_path, monkeypatch):
    from wobblejax import _fit_stances
    from wobblejax._plot import fits

    titles = []
    monkeypatch.setattr(_fit_stances, "fit_stances", lambda *a, **k: _fake_stance_fit())
    monkeypatch.setattr(fits, "plot_stance_fit", lambda fit, title: titles.append(title) or fits.subplots()[0])
    assert main(["fit-body", TRIAL, *READ, "--stances", "2", "--plot", str(tmp_path / "fit.png")]) == 0
    assert titles == [f"fit-body {os.path.basename(TRIAL)}: 2 stances"] and (tmp_path / "fit.png").exists()
