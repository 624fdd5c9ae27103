"""Strict CSV reading: every bad case is one line naming the file and the line; units; no velocity."""

import numpy as np
import pytest

import wobblejax as wj
from wobblejax._io import MIN_SAMPLES


def rows(n=12, dt=1e-4):
    t = np.arange(n) * dt
    x = 1.0 * t - 20 * t**2
    f = 1e6 * np.maximum(x, 0) ** 1.4
    return t, x, f


def write(tmp_path, text, name="curve.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


def good_text(header="time_s,deformation_m,force_N", n=12, scale=(1.0, 1.0, 1.0)):
    t, x, f = rows(n)
    lines = [header] + [
        f"{float(a * scale[0])!r},{float(b * scale[1])!r},{float(c * scale[2])!r}"
        for a, b, c in zip(t, x, f, strict=True)
    ]
    return "\n".join(lines) + "\n"


def expect_error(path, line, match, reader=wj.read_pendulum_csv, **kwargs):
    with pytest.raises(ValueError) as info:
        reader(path, **kwargs)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{path}:{line}: "), message
    assert match in message, message


def test_reads_si_units_comments_and_blank_lines(tmp_path):
    text = "# pendulum test, heel, 8.5 kg\n" + good_text() + "\n\n"
    curve = wj.read_pendulum_csv(write(tmp_path, text))
    t, x, f = rows()
    np.testing.assert_allclose(curve.time, t)
    np.testing.assert_allclose(curve.deformation, x)
    np.testing.assert_allclose(curve.force, f)
    assert curve.velocity is None and curve.source.endswith("curve.csv")


def test_units_mm_kn_ms_and_velocity(tmp_path):
    t, x, f = rows()
    v = np.gradient(x, t)
    lines = ["time_ms, deformation_mm, force_kN, velocity_m_s"]
    lines += [
        f"{float(a * 1e3)!r},{float(b * 1e3)!r},{float(c / 1e3)!r},{float(d)!r}"
        for a, b, c, d in zip(t, x, f, v, strict=True)
    ]
    curve = wj.read_pendulum_csv(write(tmp_path, "\n".join(lines)))
    np.testing.assert_allclose(curve.time, t, rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(curve.deformation, x, rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(curve.force, f, rtol=1e-12)
    np.testing.assert_allclose(curve.velocity, v)
    # columns may come in any order
    swapped = "force_N,time_s,deformation_m\n" + "\n".join(
        f"{float(c)!r},{float(a)!r},{float(b)!r}" for a, b, c in zip(t, x, f, strict=True)
    )
    np.testing.assert_allclose(wj.read_pendulum_csv(write(tmp_path, swapped, "b.csv")).force, f)


def test_empty_file(tmp_path):
    expect_error(write(tmp_path, ""), 1, "empty file")
    expect_error(write(tmp_path, "# only a comment\n\n", "c.csv"), 1, "empty file")


def test_header_problems(tmp_path):
    body = good_text().split("\n", 1)[1]
    expect_error(write(tmp_path, "time_s,force_N\n" + body), 1, "missing column deformation_m or deformation_mm")
    expect_error(write(tmp_path, "time_s,deformation_cm,force_N\n" + body), 1, "unknown unit 'cm'")
    expect_error(write(tmp_path, "time_s,deformation_m,force_lbf\n" + body), 1, "unknown unit 'lbf'")
    expect_error(write(tmp_path, "time_s,deformation,force_N\n" + body), 1, "unknown unit '(none)'")
    expect_error(write(tmp_path, "time_s,deformation_m,force_N,temp_C\n" + body), 1, "unknown column 'temp_C'")
    expect_error(write(tmp_path, "time_s,deformation_m,force_N,force_kN\n" + body), 1, "force given twice")
    expect_error(write(tmp_path, body), 1, "no header line")
    expect_error(write(tmp_path, "# comment\n\ntime_s,force_N\n" + body), 3, "missing column")


def test_cell_problems(tmp_path):
    lines = good_text().splitlines()
    cases = [
        ("abc", "'abc' is not a number"),
        ("nan", "'nan' is not a finite number"),
        ("inf", "'inf' is not a finite number"),
        ("", "'' is not a number"),
    ]
    for k, (cell, match) in enumerate(cases):
        bad = list(lines)
        bad[5] = ",".join([bad[5].split(",")[0], bad[5].split(",")[1], cell])
        expect_error(write(tmp_path, "\n".join(bad), f"c{k}.csv"), 6, match)
    bad = list(lines)
    bad[4] = bad[4] + ",1.0"
    expect_error(write(tmp_path, "\n".join(bad), "cells.csv"), 5, "expected 3 cells, got 4")


def test_time_must_increase(tmp_path):
    lines = good_text().splitlines()
    bad = list(lines)
    bad[7] = bad[6]  # repeated time
    expect_error(write(tmp_path, "\n".join(bad)), 8, "time does not increase")
    bad = list(lines)
    bad[3], bad[4] = bad[4], bad[3]
    expect_error(write(tmp_path, "\n".join(bad), "swap.csv"), 5, "time does not increase")


def test_too_few_samples(tmp_path):
    expect_error(write(tmp_path, good_text(n=MIN_SAMPLES - 1)), MIN_SAMPLES, f"a curve needs at least {MIN_SAMPLES}")
    expect_error(write(tmp_path, "time_s,deformation_m,force_N\n", "h.csv"), 1, "only 0 data rows")
    assert len(wj.read_pendulum_csv(write(tmp_path, good_text(n=MIN_SAMPLES), "ok.csv")).time) == MIN_SAMPLES


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such file"):
        wj.read_pendulum_csv(tmp_path / "nope.csv")
    with pytest.raises(IsADirectoryError):
        wj.read_pendulum_csv(tmp_path)


def test_grf_reader(tmp_path):
    t = np.arange(20) * 1e-3
    f = 1500 * np.sin(np.pi * t / t[-1])
    curve = wj.read_grf_csv(
        write(tmp_path, "time_s,force_N\n" + "\n".join(f"{float(a)!r},{float(b)!r}" for a, b in zip(t, f, strict=True)))
    )
    np.testing.assert_allclose(curve.force, f)
    kn = write(
        tmp_path,
        "time_s,force_kN\n" + "\n".join(f"{float(a)!r},{float(b / 1e3)!r}" for a, b in zip(t, f, strict=True)),
        "kn.csv",
    )
    np.testing.assert_allclose(wj.read_grf_csv(kn).force, f)
    bw = write(
        tmp_path,
        "time_s,force_BW\n" + "\n".join(f"{float(a)!r},{float(b / (70 * 9.81))!r}" for a, b in zip(t, f, strict=True)),
        "bw.csv",
    )
    np.testing.assert_allclose(wj.read_grf_csv(bw, body_mass=70.0).force, f)
    expect_error(bw, 1, "force_BW is in body weights", reader=wj.read_grf_csv)
    expect_error(write(tmp_path, "time_s,deformation_m\n0,0\n", "g.csv"), 1, "unknown column 'deformation_m'",
                 reader=wj.read_grf_csv)  # fmt: skip
    expect_error(write(tmp_path, "time_s,force_N\n" + "0,1\n" * 10, "r.csv"), 3, "time does not increase",
                 reader=wj.read_grf_csv)  # fmt: skip
    with pytest.raises(ValueError, match="body mass"):
        wj.read_grf_csv(bw, body_mass=-1.0)


def test_curve_without_velocity_column_estimates_the_impact(tmp_path):
    run = wj.pendulum(wj.Shoe.hard(), 8.5, 0.9, t1=511 * 1.5e-4, save_dt=1.5e-4)  # the shared window
    curve = wj.PendulumCurve.from_run(run)
    lines = ["time_s,deformation_mm,force_kN"]
    lines += [
        f"{float(a + 1.25)!r},{float(b * 1e3)!r},{float(c / 1e3)!r}"
        for a, b, c in zip(curve.time, curve.deformation, curve.force, strict=True)
    ]
    read = wj.read_pendulum_csv(write(tmp_path, "\n".join(lines)))
    assert read.velocity is None
    v0, t_contact = read.impact(8.5)
    assert v0 == pytest.approx(0.9, rel=2e-4)  # trapezoidal quadrature at 6.7 kHz
    assert t_contact == pytest.approx(1.25, abs=1e-9)


@pytest.mark.parametrize("column", ["force", "deformation"])
def test_a_curve_that_never_presses_is_refused(tmp_path, column):
    t, x, f = rows()
    values = {"deformation": x, "force": f}
    values[column] = -np.abs(values[column])  # never into the ground
    cells = zip(t.tolist(), values["deformation"].tolist(), values["force"].tolist(), strict=True)
    text = "time_s,deformation_m,force_N\n" + "".join(f"{a!r},{b!r},{c!r}\n" for a, b, c in cells)
    expect_error(write(tmp_path, text), 1, f"{column}_{'N' if column == 'force' else 'm'} is never positive")


def test_a_grf_that_is_never_positive_is_refused(tmp_path):
    path = write(tmp_path, "time_s,force_N\n" + "".join(f"{k * 1e-3!r},0.0\n" for k in range(12)), "g.csv")
    expect_error(path, 1, "force_N is never positive", reader=wj.read_grf_csv)
