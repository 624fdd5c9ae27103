"""The multi-stance body fit: recovery from a synthetic trace made by the scipy reference, and the CLI.

The trace is built from tests/reference.py (apart from the package): each stance is the reference
GRF of a known runner from its own touchdown velocity, started between samples (a sub-sample
touchdown the fit must find as the nuisance ``dt_k``), sampled at 1 kHz, then ramped down to zero
so that the stance finder sees a toe-off. The fit window (60 ms) lies before the ramp.
"""


import numpy as np
import pytest
import reference as ref

import wobblejax as wj
from wobblejax._fit_stances import fit_stances
from wobblejax.cli import main

RATE = 1000.0
RUNNER = dict(ref.TABLE1, k1=7.5e3, c1=260.0)
V0S = (0.9, 1.1)
ONSETS = (0.0503, 0.4507)  # s: first contact of each stance, between samples


def _trace():
    return wj.ForcePlate(*ref.stance_trace(RUNNER, V0S, ONSETS, duration=0.8), RATE)


@pytest.mark.slow
def test_recovers_a_known_runner_and_the_touchdown_offsets():
    found = wj.stances(_trace())
    assert len(found) == 2
    fit = fit_stances(found, body=wj.Body(), free=("k1", "c1"), window=0.06, screen=0, v0=1.0)
    assert fit.result.converged
    assert fit.values["k1"] == pytest.approx(7.5e3, rel=1e-2)
    assert fit.values["c1"] == pytest.approx(260.0, rel=1e-2)
    np.testing.assert_allclose(fit.v0, V0S, rtol=1e-2)
    # the offset: first contact (known) to the touchdown the stance finder interpolated
    np.testing.assert_allclose(fit.dt, [s.touchdown - onset for s, onset in zip(found, ONSETS)], atol=5e-5)
    assert fit.r2 > 0.999 and np.all(fit.r2_per_stance > 0.999)
    d = fit.to_dict()
    assert d["stances_used"] == [1, 2] and len(d["nuisance"]["v0_m_s"]) == 2
    assert any("toe-off is outside the fit" in n for n in d["notes"])



@pytest.mark.slow
def test_the_stance_fits_block_jacobian_equals_forward_mode_over_every_parameter():
    """``_fit_stances._jacobian`` (each stance's solve carries the shared parameters and its own v0, dt)
    is the Jacobian that ``jax.jacfwd`` of the residuals gives over every parameter."""
    import jax
    import jax.numpy as jnp

    from wobblejax import _fit_stances

    found = wj.stances(_trace())
    ts, fs = found.windows(found.select(), 0.03)
    n = max(len(t) for t in ts)
    grid = _fit_stances.StanceGrid(save_dt=_fit_stances.SAVE_DT, n_stances=len(ts))
    data = {"ts": jnp.asarray(np.array([np.pad(t, (0, n - len(t)), mode="edge") for t in ts])),
            "grf": jnp.asarray(np.array([np.pad(f, (0, n - len(f))) for f in fs])),
            "weight": jnp.asarray(np.array([np.pad(np.ones(len(t)), (0, n - len(t))) for t in ts])),
            "t1": jnp.asarray(0.05), "grid": grid}  # fmt: skip
    params = {k: jnp.asarray(float(v)) for k, v in {**ref.TABLE1, **ref.HARD, "area": 2.0}.items()}
    params.update({"v0_1": jnp.asarray(0.9), "v0_2": jnp.asarray(1.2), "dt_1": jnp.asarray(0.001),
                   "dt_2": jnp.asarray(0.003)})  # fmt: skip
    names = ("k1", "c1", "m1", "v0_1", "v0_2", "dt_1", "dt_2")
    values = jnp.stack([params[k] for k in names])

    def dense(v):
        return _fit_stances._residuals({**params, **dict(zip(names, v))}, data)

    r, jac = jax.jit(lambda v: _fit_stances._jacobian({**params, **dict(zip(names, v))}, data, names))(values)
    np.testing.assert_allclose(r, dense(values), rtol=1e-13, atol=1e-9)
    expected = jax.jit(jax.jacfwd(dense))(values)
    scale = np.max(np.abs(expected), axis=0)
    assert np.all(scale > 0)
    np.testing.assert_allclose(jac / scale, expected / scale, rtol=0, atol=1e-12)
    assert np.all(np.asarray(jac)[: n, 4] == 0) and np.all(np.asarray(jac)[n:, 3] == 0)  # v0_2 off stance 1, v0_1 off 2


def test_cli_fit_body_stances_bad_input(tmp_path, capsys):
    path = str(wj.example_trial())
    plot = tmp_path / "f.png"
    assert main(["fit-body", path, "--rate", "300", "--vertical", "Fy", "--stances", "x", "--plot", str(plot)]) == 2
    assert "--stances takes" in capsys.readouterr().err and not plot.exists()
    assert main(["fit-body", path, "--rate", "300", "--vertical", "Fy", "--stances", "200"]) == 2
    assert "count must be 1 to 81" in capsys.readouterr().err
    assert main(["fit-body", path, "--rate", "300", "--vertical", "Fy", "--free", "v0"]) == 2
    assert main(["fit-body", path, "--rate", "300", "--vertical", "Fy", "--mass", "20", "--stances", "2"]) == 2
    assert "whole strides" in capsys.readouterr().err


def test_cli_identify_bad_input_writes_nothing(tmp_path, capsys):
    path = str(wj.example_trial())
    out = tmp_path / "report"
    assert main(["identify", path, "--rate", "300", "--out", str(out)]) == 2  # which column is vertical?
    assert "--vertical" in capsys.readouterr().err and not out.exists()
    nan_file = tmp_path / "nan.txt"
    lines = wj.example_trial().read_text().splitlines()
    lines[100] = lines[100].replace(lines[100].split("\t")[2], "NaN", 1)
    nan_file.write_text("\n".join(lines) + "\n")
    assert main(["identify", str(nan_file), "--rate", "300", "--vertical", "Fy", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "nan.txt:101: Fy: 'NaN' is not a finite number" in err and not out.exists()
    assert not list(tmp_path.glob(".report.*"))


def _bad_files(tmp_path):
    """One file (and its extra options) per bad-input case of the issue."""
    from test_forceplate import _stance_train, _write

    t, f = _stance_train(4)
    idx = np.arange(1, t.size + 1)
    cut_t, cut_f = _stance_train(1, lead=0.0)
    t6, f6 = _stance_train(6)
    weight = float(np.mean(f6[int(0.05 * 300):int((0.05 + 4 * 0.36) * 300)]) / wj.GRAVITY)
    nan_f = f.copy()
    nan_f[40] = np.nan
    return {
        "no stance": (_write(tmp_path / "flat.txt", ["Time", "Fy"], zip(idx, 0.005 * f)), ["--rate", "300"],
                      "no stance: the force never"),
        "one cut-off stance": (_write(tmp_path / "cut.txt", ["time_s", "Fy"], zip(cut_t[5:-5], cut_f[5:-5])), [],
                               "no full stance"),
        "wrong sign": (_write(tmp_path / "neg.txt", ["time_s", "Fy"], zip(t, -f)), [], "mostly negative"),
        "kN read as N": (_write(tmp_path / "kn.txt", ["time_s", "Fy"], zip(t6, f6 / 1e3)),
                         ["--mass", f"{weight:.4f}", "--threshold", "0.02"], "whole strides"),
        "kN below the threshold": (_write(tmp_path / "kn2.txt", ["time_s", "Fy"], zip(t6, f6 / 1e3)),
                                   ["--mass", f"{weight:.4f}"], "in kN"),
        "NaN sample": (_write(tmp_path / "nan.txt", ["Time", "Fy"], zip(idx, nan_f)), ["--rate", "300"],
                       "nan.txt:42: Fy: 'nan' is not a finite number"),
        "rate against the time column": (_write(tmp_path / "sec.txt", ["time_s", "Fy"], zip(t, f)),
                                         ["--rate", "250"], "rate 250 Hz does not match"),
    }  # fmt: skip


@pytest.mark.parametrize("case", ["no stance", "one cut-off stance", "wrong sign", "kN read as N",
                                  "kN below the threshold", "NaN sample", "rate against the time column"])  # fmt: skip
def test_cli_identify_bad_input_one_line_exit_2_nothing_written(tmp_path, capsys, case):
    path, extra, message = _bad_files(tmp_path)[case]
    out = tmp_path / "report"
    assert main(["identify", str(path), "--vertical", "Fy", *extra, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and "Traceback" not in err
    assert not out.exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".report")]


@pytest.mark.slow
def test_cli_identify_end_to_end_on_the_shipped_trial(tmp_path, capsys, monkeypatch):
    import wobblejax._identify as report

    out = tmp_path / "report"
    args = ["identify", str(wj.example_trial()), "--rate", "300", "--vertical", "Fy", "--mass", "69",
            "--stances", "2", "--screen", "64", "--out", str(out)]  # fmt: skip
    code = main(args)
    assert "wrote" in capsys.readouterr().out
    text = (out / "report.md").read_text()
    # the exit rule of every fitting command: 1 when the fit stopped without converging (the report written)
    assert code == (1 if "not on a convergence test" in text else 0)
    assert "## Verdict" in text and "R^2 over touchdown to the active peak" in text and "| k1 |" in text
    for name in ("stances.png", "fit.png", "ensemble.png"):
        assert f"]({name})" in text
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]  # no temporary folder left
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    # atomic: a run that fails while writing leaves the earlier report as it was, and no temporary folder
    def broken(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(report, "_figures", broken)
    assert main(args) != 0
    capsys.readouterr()
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]


def test_impact_errors_of_stances_without_an_impact_peak():
    """A runner without an impact peak (a forefoot strike, a filtered trace: OpenSim's grf_run.mot)
    has none measured: no error is computed against it, and the report and the CLI say so."""
    from wobblejax import _fit_stances, _identify

    rate, contact, flight = 1000.0, 0.25, 0.12
    t = np.arange(0.0, 4 * (contact + flight) + 0.1, 1 / rate)
    phase = (t - 0.05) % (contact + flight)
    force = np.where((t > 0.05) & (phase < contact), 1800.0 * np.sin(np.pi * phase / contact), 0.0)
    found = wj.stances(wj.ForcePlate(t, force, rate))
    assert np.all(np.isnan(found.metric("impact_peak_N")))
    imp = _fit_stances._impact_errors(found, np.array([0, 1]), wj.Body(), wj.Shoe.hard(), 2.0,
                                      [wj.touchdown_state(0.6)] * 2, np.zeros(2))  # fmt: skip
    assert imp["measured_peak_N"] is None and imp["peak_error_rel"] is None and imp["time_error_s"] is None
    assert imp["model_has_impact_peak"] == 2 and imp["model_peak_N"] > 0  # Table 1 on the hard shoe has one

    class Fit:  # the fields the verdict reads
        impact, r2, r2_per_stance, names, poorly_determined = imp, 0.9, np.array([0.9]), ("m1",), ()
        result = type("R", (), {"converged": True})()

    text = "\n".join(_identify._verdict(Fit(), {"r2_ensemble": 0.9, "r2_table": 0.5}))
    assert "have no impact peak" in text and "has one" in text


def test_the_screens_impact_peak_is_the_first_local_maximum_within_50_ms():
    """``_grid_impact`` follows the definition of ``wj.metrics`` on a grid: the first local maximum
    within 50 ms (a later or no maximum: NaN); ``_screen_impact_errors`` compares it with the mean of
    the measured stances, each at the candidate's own best offset."""
    from wobblejax._fit_stances import _grid_impact, _screen_impact_errors

    ts = np.arange(0.0, 0.12, 2.5e-4)
    two_peaks = 1200 * np.exp(-(((ts - 0.030) / 0.008) ** 2)) + 1800 * np.exp(-(((ts - 0.090) / 0.03) ** 2))
    peak, when = (float(v) for v in _grid_impact(ts, two_peaks))
    i = int(np.argmax(np.where(ts < 0.05, two_peaks, 0)))
    assert when == ts[i] and peak == two_peaks[i] and abs(when - 0.030) < 1e-3
    assert all(np.isnan(float(v)) for v in _grid_impact(ts, 1800 * np.sin(np.pi * ts / 0.24)))  # rises past 50 ms
    late = 1500 * np.exp(-(((ts - 0.070) / 0.01) ** 2))  # its only maximum at 70 ms
    assert np.isnan(float(_grid_impact(ts, late)[0]))

    class Measured:  # two stances, impact peaks 1000 and 1200 N at 30 and 34 ms after the threshold
        def metric(self, key):
            values = {"impact_peak_N": [1000.0, 1200.0, 9e9], "impact_time_s": [0.030, 0.034, 0.0]}
            return np.array(values[key])

    errors = _screen_impact_errors(Measured(), [0, 1], np.array([1210.0, np.nan]), np.array([0.036, np.nan]),
                                   np.array([[0.002, 0.004], [0.0, 0.0]]))  # fmt: skip
    np.testing.assert_allclose(errors[0], [1210.0 / 1100.0 - 1, 0.036 - 0.035], rtol=1e-12)
    assert np.all(np.isnan(errors[1]))


@pytest.mark.slow
def test_the_lower_body_velocity_prototype_recovers_a_known_ratio():
    """The prototype ``v_lower_ratio``: stances made by the scipy reference with m1, m2 at 1.3 v0 and
    m3, m4 at v0 are fitted back to the ratio, the v0s and the offsets; without it, every mass at v0."""
    from wobblejax._fit_stances import _touchdown

    np.testing.assert_array_equal(_touchdown({}, 0.7), wj.touchdown_state(0.7))
    np.testing.assert_allclose(_touchdown({"v_lower_ratio": 1.3}, 0.7), [0, 0, 0, 0, 0.91, 0.91, 0.7, 0.7])
    y0s = [[0.0] * 4 + [1.3 * v0] * 2 + [v0] * 2 for v0 in V0S]
    found = wj.stances(wj.ForcePlate(*ref.stance_trace(RUNNER, V0S, ONSETS, y0s=y0s, duration=0.8), RATE))
    fit = fit_stances(found, body=wj.Body(**RUNNER), free=("v_lower_ratio",), window=0.06, screen=0, v0=1.0)
    assert fit.result.converged
    assert fit.values["v_lower_ratio"] == pytest.approx(1.3, rel=1e-3)
    np.testing.assert_allclose(fit.v0, V0S, rtol=1e-3)
    assert fit.r2 > 0.9999 and fit.to_dict()["units"]["v_lower_ratio"] == ""
