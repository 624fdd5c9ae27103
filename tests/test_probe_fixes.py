"""Defects found by a hostile probe (issue 15), each pinned: fits, readers, CLI checks, messages."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import wobblejax as wj
from wobblejax import _fit
from wobblejax.cli import main as cli_main


def _decay(p, d):
    return p["a"] * jnp.exp(-p["k"] * d["x"]) - d["y"]


def test_best_start_merged_into_a_converged_basin_is_converged(monkeypatch):
    """Start 0 converges (loosely), start 1 reaches the same basin at a lower cost and is stopped
    there by the merge test: the fit found its optimum and must say so (was converged=False)."""
    x = np.linspace(0, 3, 40)
    y = 2.0 * np.exp(-1.3 * x) + 0.01 * np.random.default_rng(0).standard_normal(40)
    data = {"x": x, "y": y}
    tight = _fit.fit(_decay, {"a": 2.0, "k": 1.3}, data, ftol=1e-15, xtol=1e-15, gtol=1e-15)
    inner, calls = _fit._run_start, []

    def run_start(*args):  # the second start stops by the merge test (reason 8), as in the probe
        out = list(inner(*args))
        calls.append(1)
        if len(calls) == 2:
            out[6] = jnp.asarray(8)
        return tuple(out)

    monkeypatch.setattr(_fit, "_run_start", run_start)
    res = _fit.fit(_decay, {"a": 3.0, "k": 2.0}, data, starts=[{}, tight.values], ftol=0.3, xtol=0.0, gtol=0.0)
    assert res.best_start == 1 and res.starts[1]["reason"].startswith("merged")
    assert res.starts[1]["cost"] < res.starts[0]["cost"]
    assert res.converged and not any("did not converge" in w for w in res.warnings)


# --------------------------------------------------------------------------- readers


def _write(path, header, rows, sep=","):
    path.write_text(sep.join(header) + "\n" + "\n".join(sep.join(r) for r in rows) + "\n")
    return path


def _pendulum_rows(n=12, sign=1.0, dt=1e-4, t0=0.0):
    t = t0 + dt * np.arange(n)
    x = 1e-3 * np.sin(np.linspace(0, np.pi, n))
    f = sign * 4e3 * np.sin(np.linspace(0, np.pi, n)) ** 1.5
    return [(f"{a:.6g}", f"{b:.6g}", f"{c:.6g}") for a, b, c in zip(t, x, f)]


def test_mostly_negative_force_is_refused_with_the_sign_hint(tmp_path):
    rows = _pendulum_rows(sign=-1.0)
    rows[3] = (rows[3][0], rows[3][1], "2.5")  # a few noise samples above zero
    path = _write(tmp_path / "p.csv", ("time_s", "deformation_m", "force_N"), rows)
    with pytest.raises(ValueError, match=r"force_N is mostly negative \(10 of 12 samples\).*flip"):
        wj.read_pendulum_csv(path)
    grf = _write(tmp_path / "g.csv", ("time_s", "force_N"), [(r[0], r[2]) for r in rows])
    with pytest.raises(ValueError, match="force_N is mostly negative"):
        wj.read_grf_csv(grf)


def test_partly_negative_deformation_is_warned_about(tmp_path):
    rows = _pendulum_rows()
    rows[-1] = (rows[-1][0], "-0.0002", rows[-1][2])
    path = _write(tmp_path / "p.csv", ("time_s", "deformation_m", "force_N"), rows)
    with pytest.warns(UserWarning, match=r"deformation_m is negative in 1 of 12 samples \(down to -0.0002\)"):
        wj.read_pendulum_csv(path)


@pytest.mark.parametrize(
    "sep, decimal, message",
    [(";", ".", "separated by semicolons;"), ("\t", ".", "separated by tabs;"),
     (";", ",", "separated by semicolons and decimal commas")],
)  # fmt: skip
def test_other_separators_are_named(tmp_path, sep, decimal, message):
    rows = [tuple(c.replace(".", decimal) for c in r) for r in _pendulum_rows()]
    path = _write(tmp_path / "p.csv", ("time_s", "deformation_m", "force_N"), rows, sep=sep)
    with pytest.raises(ValueError, match=message) as info:
        wj.read_pendulum_csv(path)
    assert "unknown unit" not in str(info.value) and str(info.value).startswith(f"{path}:1:")


def test_stance_times_that_cannot_be_a_stance_are_refused(tmp_path, capsys):
    from wobblejax._io import check_stance_times

    t = 1e-3 * np.arange(250)
    check_stance_times(t, "ok")  # a 0.25 s stance from touchdown
    with pytest.raises(ValueError, match="time starts at 12.345 s, far from touchdown.*--threshold"):
        check_stance_times(12.345 + t, "late")
    with pytest.raises(ValueError, match="time spans 249 s, which cannot be one stance.*time_ms"):
        check_stance_times(1e3 * t, "ms")
    rows = [(f"{12.345 + a:.6f}", f"{1e3 * np.sin(np.pi * a / 0.25) + 1:.3f}") for a in t]
    path = _write(tmp_path / "g.csv", ("time_s", "force_N"), rows)
    assert cli_main(["fit-body", str(path)]) == 2
    err = capsys.readouterr().err
    assert "time starts at 12.345 s" in err and err.count("\n") == 1
    rows = _pendulum_rows(n=101, dt=0.1)  # a 10 ms impact in ms, labelled s
    ms = _write(tmp_path / "ms.csv", ("time_s", "deformation_m", "force_N"), rows)
    assert cli_main(["fit-shoe", str(ms), "--mass", "8.5"]) == 2
    assert "cannot be one stance" in capsys.readouterr().err


def test_a_fit_that_determines_nothing_exits_non_zero(capsys):
    from types import SimpleNamespace

    from wobblejax._commands._common import determined, fit_status

    names = ("a", "b")
    nothing = SimpleNamespace(names=names, converged=True, identifiable={"a": True, "b": False},
                              ci95={"a": (1e-160, 1e150), "b": (np.nan, np.nan)},
                              transforms={"a": "log", "b": "log"})  # fmt: skip
    assert determined(nothing) == [] and fit_status(nothing, "fit-shoe") == 1
    assert "no free parameter is determined" in capsys.readouterr().err
    one = SimpleNamespace(**{**vars(nothing), "ci95": {"a": (0.5, 2.0), "b": (np.nan, np.nan)}})
    assert determined(one) == ["a"] and fit_status(one, "fit-shoe") == 0


# --------------------------------------------------------------------------- CLI checks and messages


def test_sweep_grf_plot_is_checked_before_the_work(tmp_path, capsys, monkeypatch):
    from wobblejax import _sweep

    monkeypatch.setattr(_sweep, "_run_members", lambda *a, **k: pytest.fail("the sweep ran"))
    csv_path = tmp_path / "s.csv"
    for bad, message in ((tmp_path / "g.txt", "must end in .png"), (tmp_path / "no" / "g.png", "does not exist")):
        rc = cli_main(["sweep", "v0=0.4,0.6", "--csv", str(csv_path), "--grf-plot", str(bad)])
        err = capsys.readouterr().err
        assert rc == 2 and message in err and err.count("\n") == 1
    assert not list(tmp_path.iterdir())


def test_sweep_negative_v0_is_exit_2_like_simulate(tmp_path, capsys, monkeypatch):
    from wobblejax import _sweep

    monkeypatch.setattr(_sweep, "_run_members", lambda *a, **k: pytest.fail("the sweep ran"))
    assert cli_main(["sweep", "v0=-0.5,0.5"]) == 2
    assert "v0 must be finite and >= 0 m/s, got -0.5" in capsys.readouterr().err
    assert cli_main(["sweep", "k1=5e3,6e3", "--v0", "-1"]) == 2
    assert "--v0 must be finite and >= 0 m/s, got -1" in capsys.readouterr().err
    assert cli_main(["simulate", "--v0", "-1"]) == 2
    assert "v0 must be finite and >= 0 m/s" in capsys.readouterr().err


def test_mass_ratio_message_prints_a_number(capsys):
    assert cli_main(["sweep", "r_lm=0,1"]) == 2
    err = capsys.readouterr().err
    assert "r_lm must be > 0, got 0" in err and "np.float64" not in err


def _exit_code(argv) -> int:
    try:
        return cli_main(argv)
    except SystemExit as stop:  # argparse refuses an option's value
        return stop.code


def test_t1_limits_name_t1_and_are_refused_from_the_arithmetic(capsys):
    assert _exit_code(["simulate", "--t1", "1e-6"]) == 2
    err = capsys.readouterr().err
    assert "--t1 must be at least 0.0001 s" in err and "save_dt" not in err
    assert _exit_code(["simulate", "--t1", "1e6"]) == 2
    assert "--t1 must be below 1000 s" in capsys.readouterr().err
    with pytest.raises(ValueError, match="at most 1e\\+07"):  # no 640 GB allocation first
        wj.simulate(wj.Body(), wj.Shoe.hard(), t1=1e6)


# --------------------------------------------------------------------------- model edge cases


@pytest.mark.slow
def test_negative_v0_under_vmap_is_invalid_input():
    shoe = wj.Shoe.hard()
    runs = jax.vmap(lambda v: wj.simulate(wj.Body(), shoe, v0=v, t1=0.02, throw=False))(jnp.array([-0.3, 0.5]))
    assert runs.status.tolist() == [1, 0]
    m = wj.metrics(runs)
    assert np.isnan(m.impact_peak[0]) and not bool(m.has_impact_peak[0]) and bool(m.has_impact_peak[1])
    with pytest.raises(Exception, match="invalid input"):
        jax.jit(lambda v: wj.simulate(wj.Body(), shoe, v0=v, t1=0.02).grf)(-0.3).block_until_ready()


@pytest.mark.slow
def test_zero_grf_has_no_active_peak():
    shoe = wj.replace(wj.Shoe.hard(), a=0.0, c=0.0)
    run = wj.simulate(wj.Body(), shoe, t1=0.02)
    assert float(np.max(np.abs(run.grf))) == 0.0
    m = wj.metrics(run)
    assert not bool(m.has_active_peak) and np.isnan(m.active_peak)
    assert not bool(m.has_impact_peak) and not bool(m.took_off)
