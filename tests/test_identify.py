"""Body identification from a GRF curve: recovery, intervals, identifiability, profile, CLI.

The synthetic curves come from the independent scipy reference (tests/reference.py), not from
wobblejax, so a recovery checks the model and the fit together. Windows are short (80 ms: the
impact peak and the rise to the active phase; 30 ms for the unidentifiable case) to keep the file
fast; the fits compile once per set of free names.
"""

import csv
import json

import numpy as np
import pytest
import reference as ref

import wobblejax as wj
from wobblejax._fit_body import check_structure, fit_body, profile_likelihood
from wobblejax.cli import main

T1, DT = 0.08, 5e-4  # s: 161 samples at 2 kHz
#: A runner that is not Table 1, so that no default can pass for a recovered value.
RUNNER = dict(ref.TABLE1, m1=7.0, k1=7.5e3, c1=260.0, k2=5.0e3, c2=720.0)
FREE = ("k1", "c1", "k2", "c2")


def curve(body=RUNNER, *, t1=T1, noise=0.0, seed=0, v0=0.6):
    ts, grf, *_ = ref.solve(body=body, shoe=ref.HARD, v0=v0, t1=t1, dt=DT)
    if noise:
        grf = grf + noise * grf.max() * np.random.default_rng(seed).standard_normal(grf.size)
    return ts, grf


def away(truth, names, factor=0.3):
    """Starts 30% away from the truth, alternately above and below."""
    return {n: truth[n] * (1 + factor if i % 2 == 0 else 1 - factor) for i, n in enumerate(names)}


def base_body(**changes):
    return wj.Body(**{**{n: RUNNER[n] for n in wj.Body.FIELDS}, **changes})


@pytest.mark.parametrize(
    "free, truth_v0",
    [(FREE, 0.6), (("m1", "k1", "c2", "v0"), 0.75)],
    ids=["springs-dampers", "mass-and-v0"],
)
@pytest.mark.slow
def test_noise_free_recovery_within_half_percent(free, truth_v0):
    ts, grf = curve(v0=truth_v0)
    truth = {**RUNNER, "v0": truth_v0}
    fit = fit_body(ts, grf, wj.Shoe.hard(), free=free, body=base_body(), v0=0.6, init=away(truth, free), starts=1)
    assert fit.result.converged, fit.result.reason
    for n in free:
        assert fit[n] == pytest.approx(truth[n], rel=5e-3), n
    assert fit.rmse < 1e-3 * grf.max()  # the reference and wobblejax agree to solver tolerance
    assert not fit.poorly_determined and not fit.structural


@pytest.mark.slow
def test_intervals_cover_the_truth_with_one_percent_noise():
    covered, total, widths = 0, 0, []
    for seed in range(3):
        ts, grf = curve(noise=0.01, seed=seed)
        fit = fit_body(ts, grf, free=FREE, body=base_body(), init=away(RUNNER, FREE), starts=1)
        for n in FREE:
            lo, hi = fit.ci95[n]
            covered += lo <= RUNNER[n] <= hi
            total += 1
            widths.append(hi / lo)
        assert fit.result.residual_sd == pytest.approx(0.01 * grf.max(), rel=0.25)  # the noise, estimated
        assert set(fit.to_dict()) >= {*FREE, "ci95", "correlation", "rmse_N", "identifiability"}
    assert covered >= total - 1, f"{covered}/{total} intervals cover the truth"
    assert max(widths) < 3.0  # finite and informative (k2 is the loosest: a factor ~2 at 1% noise)


def test_k4_and_k5_enter_only_as_their_sum():
    with pytest.raises(ValueError, match=r"k4 and k5.*k4 \+ k5"):
        fit_body(*curve(), free=("k1", "k4", "k5"))
    with pytest.raises(ValueError, match="area, a and c"):
        check_structure(("area", "a", "c"))
    notes = check_structure(("k1", "k4"))
    assert len(notes) == 1 and "k4 + k5" in notes[0]
    # The model indeed only sees the sum: moving 5 kN/m from k5 to k4 leaves the GRF unchanged.
    a = wj.simulate(wj.Body(), wj.Shoe.hard(), t1=T1)
    b = wj.simulate(wj.Body(k4=15e3, k5=13e3), wj.Shoe.hard(), t1=T1)
    np.testing.assert_allclose(np.asarray(a.grf), np.asarray(b.grf), rtol=0, atol=1e-9)


@pytest.mark.slow
def test_upper_body_in_the_first_30_ms_is_reported_unidentifiable():
    """m4 and c4 barely act on the GRF before the impact peak (section 3: m4 'had no effect on the
    impact force peak'), so with 1% noise the data cannot pin them down; c1 stays determined."""
    free = ("k1", "c1", "m4", "c4")
    ts, grf = curve(t1=0.03, noise=0.01)
    fit = fit_body(ts, grf, free=free, body=base_body(), init=away(RUNNER, free), starts=1, max_iter=25)
    assert {"m4", "c4"} <= set(fit.poorly_determined)
    assert "c1" not in fit.poorly_determined
    assert any(w.startswith("m4:") for w in fit.warnings) and any(w.startswith("c4:") for w in fit.warnings)
    weakest = fit.identifiability()["weakest_direction"]
    assert max(weakest, key=lambda n: abs(weakest[n])) in ("m4", "c4")
    eig = fit.identifiability()["fisher_eigenvalues"]
    assert eig[0] < 1e-3 * eig[-1]


@pytest.mark.slow
def test_profile_likelihood_matches_laplace_interval():
    ts, grf = curve(noise=0.01, seed=1)
    profile = profile_likelihood(ts, grf, wj.Shoe.hard(), "k1", free=FREE, body=base_body(), starts=1)
    assert np.argmin(profile.delta) == len(profile.values) // 2  # the best fit is the profile's minimum
    assert np.all(np.diff(profile.delta[: len(profile.values) // 2 + 1]) < 0)
    assert np.all(np.diff(profile.delta[len(profile.values) // 2 :]) > 0)
    lo, hi = profile.ci95
    laplace = profile.best.ci95["k1"]
    assert lo == pytest.approx(laplace[0], rel=0.02) and hi == pytest.approx(laplace[1], rel=0.02)
    assert lo <= RUNNER["k1"] <= hi


def write_csv(path, ts, grf, column="force_N", scale=1.0):
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["time_s", column])
        for t, f in zip(ts, grf, strict=True):
            w.writerow([f"{t:.6f}", f"{f * scale:.9g}"])


def test_cli_fit_body_end_to_end(tmp_path, capsys):
    ts, grf = curve(noise=0.01, seed=2)
    data, plot = tmp_path / "grf.csv", tmp_path / "fit.png"
    write_csv(data, ts, grf, "force_BW", 1 / (75.0 * wj.GRAVITY))
    sets = [f"--set={n}={RUNNER[n]}" for n in ("m1",)]
    argv = ["fit-body", str(data), "--shoe", "hard", "--free", ",".join(FREE), "--body-mass", "75", "--json",
            "--plot", str(plot), "--starts", "1", *sets]  # fmt: skip
    assert main(argv) == 0
    got = json.loads(capsys.readouterr().out)
    assert set(got) >= {*FREE, "ci95", "correlation", "rmse_N", "identifiability"}
    for n in FREE:
        assert got["ci95"][n][0] < got[n] < got["ci95"][n][1]
        assert got[n] == pytest.approx(RUNNER[n], rel=0.3)
    assert got["rmse_N"] == pytest.approx(0.01 * grf.max(), rel=0.25)
    assert got["correlation"]["k1"]["k1"] == 1.0 and len(got["identifiability"]["fisher_eigenvalues"]) == 4
    inputs = got["inputs"]  # what the fit was computed from, with units
    assert inputs["body"]["m1"] == RUNNER["m1"] and inputs["shoe"] == ref.HARD
    assert inputs["file"] == str(data) and inputs["free"] == list(FREE) and inputs["v0"] == 0.6 and inputs["version"]
    from wobblejax._simulate import DEFAULT_RTOL

    assert inputs["units"]["v0"] == "m/s" and inputs["units"]["body"]["k1"] == "N/m" and inputs["rtol"] == DEFAULT_RTOL
    assert got["units"]["k1"] == "N/m" and got["units"]["rmse_N"] == "N"
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(argv[:-6] + ["--starts", "1", *sets]) == 0  # the text table
    out = capsys.readouterr().out
    assert "95% interval" in out and "Fisher information eigenvalues" in out


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--free", "k1,k9"], "unknown parameter 'k9'"),
        (["--free", "k4,k5"], "k4 + k5"),
        (["--starts", "0"], "--starts"),
    ],
)
def test_cli_fit_body_bad_input(tmp_path, capsys, extra, message):
    data = tmp_path / "grf.csv"
    write_csv(data, *curve(t1=0.01))
    target = tmp_path / "fit.png"
    assert main(["fit-body", str(data), "--plot", str(target), *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not target.exists()


def test_cli_fit_body_bad_csv(tmp_path, capsys):
    data = tmp_path / "grf.csv"
    data.write_text("time_s,force_N\n0.0,1.0\n0.001,nan\n")
    assert main(["fit-body", str(data)]) == 2
    err = capsys.readouterr().err.strip()
    assert str(data) in err and len(err.splitlines()) == 1
    data.write_text("time_s,force_BW\n" + "".join(f"{i * 1e-3},{i}\n" for i in range(20)))
    assert main(["fit-body", str(data)]) == 2
    assert "body mass" in capsys.readouterr().err
