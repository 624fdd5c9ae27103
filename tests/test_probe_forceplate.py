"""The force-plate path under the hostile probe of issue 33 (items 1-3, 5 and the reader's messages):
each input either reads right or is refused in one line naming the problem, exit 2."""

from __future__ import annotations

import numpy as np
import pytest

import wobblejax as wj
from wobblejax.cli import main

TRIAL = wj.example_trial()
LINES = TRIAL.read_text().splitlines()
READ = ["--vertical", "Fy", "--mass", "69"]


def _run(capsys, *argv):
    code = main(["stances", *map(str, argv)])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _one_line_error(capsys, *argv) -> str:
    code, _, err = _run(capsys, *argv)
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err, err
    return err


def _write(tmp_path, name, lines):
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return path


def test_a_missing_row_of_a_sample_index_is_named_with_or_without_the_rate(tmp_path, capsys):
    gap = _write(tmp_path, "gap.txt", LINES[:4001] + LINES[4002:])  # sed '4002d'
    err = _one_line_error(capsys, gap, *READ)
    assert "--rate" in err  # a sample index, not seconds
    err = _one_line_error(capsys, gap, *READ, "--rate", "300")
    assert "skips samples" in err and "missing" in err and "np.float64" not in err and ":4002:" in err


def _with_time(values, fmt="{:.4f}", name="Time", sep="\t"):
    rows = [sep.join([name] + LINES[0].split("\t")[1:])]
    for value, line in zip(values, LINES[1:]):
        rows.append(sep.join([fmt.format(value)] + line.split("\t")[1:]))
    return rows


def test_milliseconds_in_a_column_named_time_are_not_read_as_seconds(tmp_path, capsys):
    ms = _write(tmp_path, "ms.csv", _with_time(np.arange(9000) * 1e3 / 300, sep=","))
    err = _one_line_error(capsys, ms, *READ)
    assert "ms" in err and "--rate" in err
    code, out, _ = _run(capsys, ms, *READ, "--rate", "300")  # with the rate its steps say ms
    assert code == 0 and out.startswith("81 full stances")


def test_a_time_column_rounded_to_milliseconds_matches_its_rate(tmp_path, capsys):
    rounded = _write(tmp_path, "r3.txt", _with_time(np.arange(9000) / 300, fmt="{:.3f}"))
    code, out, _ = _run(capsys, rounded, *READ, "--rate", "300")
    assert code == 0 and out.startswith("81 full stances")
    gap_s = _write(tmp_path, "gap_s.txt", _with_time(np.delete(np.arange(9000), 4000) / 300)[:-1])
    err = _one_line_error(capsys, gap_s, *READ, "--rate", "300")
    assert "missing" in err


def test_release_zero_does_not_join_stances_across_flight(capsys):
    found = wj.stances(wj.read_force_plate(TRIAL, rate=300, vertical="Fy"), release=0.0)
    assert len(found) == 81 and found.metric("contact_time_s").max() < 0.3


def test_stances_that_cannot_be_running_are_refused():
    trace = wj.read_force_plate(TRIAL, rate=300, vertical="Fy")
    slow = wj.ForcePlate(time=trace.time * 1000, force=trace.force, rate=0.3, source="ms-as-s")
    with pytest.raises(ValueError, match="a running stance lasts 0.1-0.5 s"):
        wj.stances(slow, lowpass=None)


def test_the_mass_is_checked_with_one_stance(tmp_path, capsys):
    one = _write(tmp_path, "one.txt", LINES[:1] + LINES[100:400])  # two full stances: no whole stride
    found = wj.stances(wj.read_force_plate(one, rate=300, vertical="Fy"), mass=69.0)
    assert len(found) == 2 and not np.isfinite(found.body_weight_N)
    err = _one_line_error(capsys, one, "--vertical", "Fy", "--rate", "300", "--mass", "1")
    assert "body weights of the 1 kg given" in err
    assert _run(capsys, one, "--vertical", "Fy", "--rate", "300", "--mass", "69")[0] == 0  # the right mass reads
    code = main(["fit-body", str(one), "--rate", "300", "--vertical", "Fy", "--stances", "1"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "give the body mass (--mass KG)" in err and "nan" not in err


def test_stance_lists_are_one_based_in_and_out(capsys):
    path = str(TRIAL)
    for text, what in (("0,5", "counts from 1"), (",", "counts from 1"), ("5,99", "stance 99 does not exist")):
        code = main(["fit-body", path, "--rate", "300", "--vertical", "Fy", "--mass", "69", "--stances", text])
        err = capsys.readouterr().err
        assert code == 2 and err.count("\n") == 1 and what in err, err


@pytest.mark.parametrize("variant", ["semicolon_decimal_comma", "quoted_header", "trailing_tab", "comma"])
def test_the_common_export_dialects_read_to_the_same_stances(tmp_path, capsys, variant):
    rows = {"semicolon_decimal_comma": [line.replace("\t", ";").replace(".", ",") for line in LINES],
            "quoted_header": ["\t".join(f'"{c}"' for c in LINES[0].split("\t"))] + LINES[1:],
            "trailing_tab": [line + "\t" for line in LINES],
            "comma": [line.replace("\t", ",") for line in LINES]}[variant]  # fmt: skip
    path = _write(tmp_path, f"{variant}.txt", rows)
    got = wj.stances(wj.read_force_plate(path, rate=300, vertical="Fy"), mass=69.0)
    want = wj.stances(wj.read_force_plate(TRIAL, rate=300, vertical="Fy"), mass=69.0)
    np.testing.assert_array_equal(got.metric("contact_time_s"), want.metric("contact_time_s"))
    np.testing.assert_array_equal(got.metric("active_peak_N"), want.metric("active_peak_N"))


def test_messages_name_the_problem(tmp_path, capsys):
    repeat = _write(tmp_path, "repeat.txt", LINES[:4001] + [LINES[4000]] + LINES[4001:])
    err = _one_line_error(capsys, repeat, *READ, "--rate", "300")
    assert "does not increase (4000 after 4000)" in err and "np." not in err
    nul = tmp_path / "nul.txt"
    nul.write_bytes(b"\0" * 5000)
    err = _one_line_error(capsys, nul, *READ, "--rate", "300")
    assert "NUL" in err and "\0" not in err and len(err) < 200


def test_a_short_cut_off_stance_at_the_end_is_reported(tmp_path):
    end = next(k for k in range(8990, 8000, -1) if float(LINES[k].split("\t")[2]) > 500)
    start = next(k for k in range(end, 0, -1) if float(LINES[k].split("\t")[2]) < 20) + 1
    path = _write(tmp_path, "cut.txt", LINES[: start + 15])  # the last stance's first 50 ms
    found = wj.stances(wj.read_force_plate(path, rate=300, vertical="Fy"))
    assert any("cut off at the end" in w and "shorter than 100 ms" in w for w in found.warnings), found.warnings


def test_the_force_plate_commands_share_their_reader_options():
    """stances, fit-body and identify read a file by one set of options (issue 30, point 4)."""
    from wobblejax.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    shared = {"--rate", "--vertical", "--time", "--unit", "--mass", "--plate", "--lowpass", "--threshold", "--release"}
    for name in ("stances", "fit-body", "identify"):
        options = {o for a in sub.choices[name]._actions for o in a.option_strings}
        assert shared <= options, (name, shared - options)
    fit_body = sub.choices["fit-body"].parse_args(["f.csv", "--body-mass", "75"])
    assert fit_body.mass == 75.0  # the old name of --mass in the single-curve path still works


def test_identify_reads_with_the_shared_options(tmp_path, capsys):
    """identify takes --time and --release as stances does: both reach the reader."""
    renamed = _write(tmp_path, "renamed.txt", ["Sample\t" + "\t".join(LINES[0].split("\t")[1:])] + LINES[1:])
    code = main(["identify", str(renamed), "--rate", "300", "--vertical", "Fy", "--mass", "69", "--time", "Nope",
                 "--out", str(tmp_path / "out")])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and "no column 'Nope'" in err and not (tmp_path / "out").exists()
    code = main(["identify", str(TRIAL), "--rate", "300", "--vertical", "Fy", "--release", "30",
                 "--out", str(tmp_path / "out")])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and "release" in err and not (tmp_path / "out").exists()


def test_a_closed_pipe_ends_a_command_quietly():
    """`wobblejax stances ... --json | head -c 100` (an output larger than the pipe's buffer): no 'error:
    Broken pipe' line, the shell's status for SIGPIPE."""
    import subprocess
    import sys

    cli = [sys.executable, "-c", "from wobblejax.cli import main; raise SystemExit(main())"]
    run = subprocess.run(" ".join([*(f"'{c}'" for c in cli), "stances", f"'{TRIAL}'", "--rate", "300",
                                   "--vertical", "Fy", "--json", "| head -c 100; exit ${PIPESTATUS[0]}"]),
                         shell=True, executable="/bin/bash", capture_output=True, text=True, timeout=120)  # fmt: skip
    assert run.stdout.startswith("{") and "error" not in run.stderr, run.stderr
    assert run.returncode == 141
