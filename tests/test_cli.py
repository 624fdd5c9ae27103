"""The command line end to end: simulate's outputs and the whole `reproduce` report."""

import csv
import json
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
