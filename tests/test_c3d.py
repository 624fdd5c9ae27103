"""Reading the vertical GRF of a force plate from C3D: a good file, and every bad case (one line, the file named).

The files are written with ezc3d itself (the test extra installs it)."""

import json
import sys

import ezc3d
import numpy as np
import pytest
import reference as ref

from wobblejax._c3d import MIN_SAMPLES, read_grf_c3d, trim_to_contact
from wobblejax.cli import main

RATE = 1000.0  # Hz


def stance(n=300):
    """A GRF-like bump (N): 100 ms of flight, 150 ms of stance, then flight."""
    t = np.arange(n) / RATE
    f = np.where((t >= 0.1) & (t < 0.25), 1500.0 * np.sin(np.pi * (t - 0.1) / 0.15), 0.0)
    return t, f


def write_c3d(path, fz, *, plates=1, plate_type=2, channels=None, fz_unit="N", labels=None, platform=True, rate=RATE):
    """A C3D with 6 analog channels per plate; plate 1's Fz is ``fz`` as the plate measures it."""
    n_plates = max(plates, 1)
    n = len(fz)
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [rate]  # one analog sample a frame
    c3d["parameters"]["ANALOG"]["RATE"]["value"] = [rate]
    names = labels or [f"{q}{p + 1}" for p in range(n_plates) for q in ("Fx", "Fy", "Fz", "Mx", "My", "Mz")]
    c3d["parameters"]["ANALOG"]["LABELS"]["value"] = names
    c3d["parameters"]["ANALOG"]["USED"]["value"] = [len(names)]
    c3d["parameters"]["ANALOG"]["SCALE"]["value"] = [1.0] * len(names)
    c3d["parameters"]["ANALOG"]["OFFSET"]["value"] = [0] * len(names)
    c3d["parameters"]["ANALOG"]["UNITS"]["value"] = ([fz_unit] * 3 + ["Nmm"] * 3) * n_plates
    analogs = np.zeros((1, len(names), n))
    analogs[0, 2] = fz
    c3d["data"]["analogs"] = analogs
    c3d["data"]["points"] = np.zeros((4, 0, n))
    if platform:
        c3d.add_parameter("FORCE_PLATFORM", "USED", [plates])
        c3d.add_parameter("FORCE_PLATFORM", "TYPE", [plate_type] * n_plates)
        c3d.add_parameter("FORCE_PLATFORM", "ZERO", [1, 0])
        c3d.add_parameter("FORCE_PLATFORM", "CORNERS", np.zeros((3, 4, n_plates)).tolist())
        c3d.add_parameter("FORCE_PLATFORM", "ORIGIN", np.zeros((3, n_plates)).tolist())
        chan = channels if channels is not None else [[6 * p + k + 1 for p in range(n_plates)] for k in range(6)]
        c3d.add_parameter("FORCE_PLATFORM", "CHANNEL", chan)
    c3d.write(str(path))
    return path


def test_reads_fz_flips_the_sign_and_converts_units(tmp_path):
    t, f = stance()
    path = write_c3d(tmp_path / "trial.c3d", -f / 1e3, fz_unit="kN")  # plate z down, kN
    ts, force, bw = read_grf_c3d(path, body_mass=75.0)
    np.testing.assert_allclose(ts, t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(force, f, rtol=1e-6, atol=1e-3)  # positive, in N (float32 in the file)
    np.testing.assert_allclose(bw, force / (75.0 * 9.81))
    ts2, f2 = trim_to_contact(ts, force, threshold=20.0)
    assert ts2[0] == 0.0 and f2[0] <= 20.0 < f2[1]
    assert 0.14 < ts2[-1] < 0.16 and f2[-1] <= 20.0  # stance ends where the force falls back


def test_second_plate_is_read_from_its_own_channels(tmp_path):
    t, f = stance()
    path = write_c3d(tmp_path / "two.c3d", f, plates=2)
    ts, force = read_grf_c3d(path, plate=1)
    np.testing.assert_allclose(force, f, rtol=1e-6, atol=1e-3)
    _, other = read_grf_c3d(path, plate=2)
    assert np.all(other == 0)
    with pytest.raises(ValueError, match="plate 3 requested but the file has 2"):
        read_grf_c3d(path, plate=3)


def bad(tmp_path, name, message, **kwargs):
    fz = kwargs.pop("fz", stance()[1])
    path = write_c3d(tmp_path / f"{name}.c3d", fz, **kwargs)
    with pytest.raises(ValueError, match=message) as info:
        read_grf_c3d(path)
    text = str(info.value)
    assert str(path) in text and "\n" not in text


def test_missing_force_platform(tmp_path):
    bad(tmp_path, "noplate", "no force platform", platform=False)
    bad(tmp_path, "unused", "no force platform", plates=0)


def test_no_fz_channel(tmp_path):
    bad(tmp_path, "badchannel", "no Fz channel", channels=[[1], [2], [9], [4], [5], [6]])
    bad(tmp_path, "shortchannel", "no Fz channel", channels=[[1], [2]])
    bad(tmp_path, "unit", "unit 'V'", fz_unit="V")
    bad(tmp_path, "type", "unsupported FORCE_PLATFORM:TYPE 9", plate_type=9)


def test_nan_and_too_few_samples(tmp_path):
    fz = stance()[1]
    fz[150] = np.nan
    bad(tmp_path, "nan", "sample 150 is not finite", fz=fz)
    bad(tmp_path, "short", f"at least {MIN_SAMPLES}", fz=np.ones(MIN_SAMPLES - 1))


def test_not_a_c3d_and_missing_file(tmp_path):
    junk = tmp_path / "junk.c3d"
    junk.write_bytes(b"this is not a c3d file")
    with pytest.raises(ValueError, match="cannot read as C3D") as info:
        read_grf_c3d(junk)
    assert str(junk) in str(info.value)
    with pytest.raises(FileNotFoundError, match="no such file"):
        read_grf_c3d(tmp_path / "missing.c3d")


def test_missing_ezc3d_names_the_extra(tmp_path, monkeypatch):
    path = write_c3d(tmp_path / "trial.c3d", stance()[1])
    monkeypatch.setitem(sys.modules, "ezc3d", None)  # import ezc3d now raises ImportError
    with pytest.raises(ImportError, match=r'pip install "wobblejax\[c3d\]"'):
        read_grf_c3d(path)


def test_cli_reports_bad_c3d_in_one_line(tmp_path, capsys):
    path = write_c3d(tmp_path / "noplate.c3d", stance()[1], platform=False)
    assert main(["fit-body", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "no force platform" in err and str(path) in err and len(err.splitlines()) == 1


@pytest.mark.slow
def test_cli_fits_a_c3d_force_plate_trace(tmp_path, capsys):
    """A gait-lab-like trace: 30 ms of flight, then 80 ms of stance from the scipy reference (1% noise),
    on plate 1 with the plate's z axis down (Fz negative); fit-body trims it to the stance and fits."""
    ts, grf, *_ = ref.solve(shoe=ref.HARD, t1=0.08, dt=5e-4)
    grf = grf + 0.01 * grf.max() * np.random.default_rng(3).standard_normal(grf.size)
    grf[0] = 0.0
    trace = np.concatenate([np.zeros(60), grf])  # 2 kHz
    path = tmp_path / "run.c3d"
    write_c3d(path, -trace, rate=2000.0)
    assert main(["fit-body", str(path), "--free", "k1,c1,k2,c2", "--starts", "1", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["n_obs"] == grf.size
    for name, truth in (("k1", 6e3), ("c1", 300.0), ("k2", 6e3), ("c2", 650.0)):
        lo, hi = got["ci95"][name]
        assert lo <= truth <= hi, name
