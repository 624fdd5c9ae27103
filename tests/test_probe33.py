"""Issue 33, the items of this branch: each test fails on main at 6222579 and passes after."""

import os
import subprocess
import sys
import warnings

import numpy as np
import pytest

import wobblejax as wj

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
    shoe = wj.Shoe.hard()

    class result:  # noqa: N801 - stands for a FitResult
        converged, reason, iterations = True, "converged", 5


def test_identify_reports_a_one_stance_file(tmp_path, monkeypatch):
    from wobblejax import _fit_stances, _identify_report

    path = _one_stance_file(tmp_path)
    ensemble = {"files": {"stances": "stances.png", "fit": "fit.png", "ensemble": "ensemble.png"},
                "r2_ensemble": 0.9, "r2_table": 0.5, "t": np.linspace(0, 0.1, 11), "mean": np.linspace(0, 1, 11),
                "fitted": np.linspace(0, 1, 11), "impact_all": {"n": 0, "mean": None, "time": None}}  # fmt: skip
    monkeypatch.setattr(_fit_stances, "fit_stances", lambda *a, **k: _FakeFit())
    monkeypatch.setattr(_identify_report, "_figures", lambda *a, **k: ensemble)
    out, _ = _identify_report.identify(path, tmp_path / "report", mass=69.0, which=1, screen=16)
    text = (out / "report.md").read_text()
    assert "1 full stance (0 cut off and dropped)" in text and "numbers 1 of 1" in text
    assert "(one stance: no SD)" in text and "fewer than 3 stances" in text and "nan" not in text
