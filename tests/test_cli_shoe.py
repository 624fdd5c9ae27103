"""`wobblejax pendulum` and `wobblejax fit-shoe` end to end."""

import csv
import json

import numpy as np
import pytest

import wobblejax as wj
from wobblejax.cli import main

PNG = b"\x89PNG\r\n\x1a\n"
DT = "0.00015"  # the sample spacing of tests/test_fit.py: the fits share one compilation


def read_rows(path):
    with open(path) as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], float)


def test_pendulum_csv_plot_and_json(tmp_path, capsys):
    curve, plot = tmp_path / "curve.csv", tmp_path / "p.png"
    args = ["pendulum", "--shoe", "hard", "--v0", "0.7", "--save-dt", DT, "--csv", str(curve), "--plot", str(plot)]
    assert main(args + ["--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    run = wj.pendulum(wj.Shoe.hard(), 8.5, 0.7, save_dt=float(DT))
    assert out["peak_force_N"] == pytest.approx(float(run.peak_force), rel=1e-12)
    assert out["contact_time_s"] == pytest.approx(float(run.contact_time), rel=1e-12)
    assert out["mass_kg"] == 8.5 and out["shoe"]["b"] == 1.38
    assert out["units"]["peak_force_N"] == "N" and out["units"]["shoe"]["a"] == "N/m^b"
    assert out["inputs"]["v0"] == 0.7 and out["inputs"]["units"]["v0"] == "m/s" and out["inputs"]["version"]
    from wobblejax._pendulum import DEFAULT_ATOL, DEFAULT_RTOL

    assert out["inputs"]["rtol"] == DEFAULT_RTOL and out["inputs"]["atol"] == DEFAULT_ATOL
    header, data = read_rows(curve)
    assert header == ["time_s", "deformation_m", "velocity_m_s", "force_N"]
    keep = np.asarray(run.in_contact)
    assert len(data) == out["samples"] == int(keep.sum())
    np.testing.assert_allclose(data[:, 3], np.asarray(run.force)[keep], atol=1e-5)
    np.testing.assert_allclose(data[:, 1], np.asarray(run.deformation)[keep], rtol=1e-9, atol=1e-15)
    assert data[-1, 0] < out["contact_time_s"] < data[-1, 0] + float(DT)  # the in-contact samples
    assert plot.read_bytes()[:8] == PNG
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary files left


def test_pendulum_noise_and_text_output(tmp_path, capsys):
    clean, noisy = tmp_path / "clean.csv", tmp_path / "noisy.csv"
    base = ["pendulum", "--v0", "1.3", "--save-dt", DT, "--no-velocity"]
    assert main(base + ["--csv", str(clean)]) == 0
    out = capsys.readouterr().out
    assert "peak force" in out
    summary = [line for line in out.splitlines() if not line.startswith("wrote")]
    assert len(summary) == 6 and len({line.index(".") for line in summary}) == 1  # decimal points aligned
    assert main(base + ["--csv", str(noisy), "--noise", "0.01", "--seed", "3"]) == 0
    header, a = read_rows(clean)
    _, b = read_rows(noisy)
    assert header == ["time_s", "deformation_m", "force_N"]
    np.testing.assert_array_equal(a[:, :2], b[:, :2])
    sd = np.std(b[:, 2] - a[:, 2])
    assert sd == pytest.approx(0.01 * a[:, 2].max(), rel=0.2)


@pytest.mark.slow
def test_fit_shoe_recovers_table2_from_cli_curves(tmp_path, capsys, monkeypatch):
    """Two curves, one without a velocity column (impact velocity estimated from the data); the
    progress line names each start (on stderr, not with --no-progress)."""
    from wobblejax import _progress

    monkeypatch.setattr(_progress, "DELAY", 0.0)  # show the progress line at once
    files = [tmp_path / "v07.csv", tmp_path / "v13.csv"]
    assert main(["pendulum", "--shoe", "hard", "--v0", "0.7", "--save-dt", DT, "--csv", str(files[0])]) == 0
    assert (
        main(["pendulum", "--shoe", "hard", "--v0", "1.3", "--save-dt", DT, "--no-velocity", "--csv", str(files[1])])
        == 0
    )
    capsys.readouterr()
    plot = tmp_path / "fit.png"
    start = ["--start", "a=3e6", "--start", "b=1.656", "--start", "c=6e4", "--start", "d=0.9", "--start", "e=1.2"]
    rc = main(["fit-shoe", *map(str, files), "--mass", "8.5", "--json", "--plot", str(plot), *start])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    out = json.loads(captured.out)
    assert list(out)[:8] == ["a", "b", "c", "d", "e", "ci95", "correlation", "rmse_N"]
    assert {"iterations", "wall_time_s", "converged", "curves"} <= set(out)
    for name, true in dict(a=1.0e6, b=1.38, c=2.0e4, d=0.75, e=1.0).items():
        assert out[name] == pytest.approx(true, rel=2e-3), name  # the estimated v0 is good to ~1e-4
        assert len(out["ci95"][name]) == 2
    assert out["correlation"]["a"]["a"] == 1.0
    assert [c["v0_source"] for c in out["curves"]] == ["velocity column", "estimated"]
    assert out["curves"][1]["v0_m_s"] == pytest.approx(1.3, rel=3e-4)
    assert plot.read_bytes()[:8] == PNG
    assert all(f"fitting (a first run also compiles), start {k} of 4" in captured.err for k in (1, 2, 3, 4))
    # text output
    assert main(["fit-shoe", *map(str, files), "--mass", "8.5", *start, "--no-progress"]) == 0
    captured = capsys.readouterr()
    text = captured.out
    assert "95% interval" in text and "RMS residual" in text and "(estimated)" in text
    assert "start 1 of" not in captured.err


@pytest.mark.parametrize(
    "content, line, message",
    [
        ("", 1, "empty file"),
        ("time_s,deformation_m\n0,0\n", 1, "missing column force_N or force_kN"),
        ("time_s,deformation_m,force_N\n" + "".join(f"{i * 1e-4},0,{'x' if i == 4 else 1}\n" for i in range(10)),
         6, "force_N: 'x' is not a number"),
        ("time_s,deformation_m,force_N\n0,0,0\n", 2, "a curve needs at least"),
    ],
)  # fmt: skip
def test_fit_shoe_bad_csv_is_one_line_error(tmp_path, capsys, content, line, message):
    path = tmp_path / "bad.csv"
    path.write_text(content)
    assert main(["fit-shoe", str(path), "--mass", "8.5"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"wobblejax fit-shoe: error: {path}:{line}: ")
    assert message in err


def test_cli_argument_errors(tmp_path, capsys):
    assert main(["fit-shoe", str(tmp_path / "missing.csv"), "--mass", "8.5"]) == 2
    assert "no such file" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:
        main(["fit-shoe", "x.csv"])  # --mass is required
    assert info.value.code == 2
    assert "--mass" in capsys.readouterr().err
    path = tmp_path / "ok.csv"
    path.write_text("time_s,deformation_m,force_N\n" + "".join(f"{i * 1e-4},{i * 1e-4},{i}\n" for i in range(10)))
    for args, message in [
        (["--mass", "8.5", "--fix", "q"], "--fix: unknown shoe parameter 'q'"),
        (["--mass", "8.5", "--start", "z=1"], "--start: unknown shoe parameter 'z'"),
        (["--mass", "-1"], "--mass must be > 0"),
        (["--mass", "8.5", "--fix", "a,b,c,d,e"], "nothing left to fit"),
    ]:
        assert main(["fit-shoe", str(path), *args]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err, err
    assert main(["pendulum", "--set", "k1=5"]) == 2
    assert "unknown shoe parameter 'k1'" in capsys.readouterr().err
    assert main(["pendulum", "--noise", "-0.1"]) == 2
    assert "--noise must be >= 0" in capsys.readouterr().err
