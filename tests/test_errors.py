"""Bad input: a one-line error naming the field and value, through the API and the CLI."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import wobblejax as wj
from wobblejax.cli import main

BAD_BODY = [("m1", 0.0), ("m3", -1.0), ("m2", float("nan")), ("k1", -5.0), ("c4", -1.0), ("k5", float("inf"))]
BAD_SHOE = [("a", float("nan")), ("c", -1.0), ("b", 0.0), ("b", 9.0), ("d", -0.1), ("e", 5.0)]


@pytest.mark.parametrize("name,value", BAD_BODY)
def test_bad_body_field(name, value):
    with pytest.raises(ValueError, match=rf"^{name} must be"):
        wj.Body(**{name: value})


@pytest.mark.parametrize("name,value", BAD_SHOE)
def test_bad_shoe_field(name, value):
    fields = dict(a=1e6, b=1.38, c=2e4, d=0.75, e=1.0) | {name: value}
    with pytest.raises(ValueError, match=rf"^{name} must be"):
        wj.Shoe(**fields)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(t1=0.0), "t1 must be"),
        (dict(t1=-1.0), "t1 must be"),
        (dict(v0=float("nan")), "v0 must be"),
        (dict(v0=-0.6), "v0 must be finite and >= 0 m/s, got -0.6"),
        (dict(area=0.0), "area must be"),
        (dict(y0=np.zeros(5)), "y0 must have shape"),
        (dict(y0=np.full(8, np.inf)), "y0 must be"),
        (dict(save_dt=0.0), "save_dt must be"),
        (dict(max_steps=0), "max_steps must be"),
    ],
)
def test_bad_simulate_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        wj.simulate(wj.Body(), wj.Shoe.hard(), **kwargs)


def test_unknown_field_in_replace():
    with pytest.raises(ValueError, match="unknown Body field 'm5'"):
        wj.replace(wj.Body(), m5=1.0)


def test_invalid_value_inside_jit_raises():
    f = jax.jit(lambda m1: wj.simulate(wj.Body(m1=m1), wj.Shoe.hard(), t1=0.01).grf)
    with pytest.raises(Exception, match="invalid input"):
        jax.block_until_ready(f(-1.0))


@pytest.mark.slow
def test_one_bad_member_of_a_batch_is_flagged_not_hidden():
    m1 = jnp.array([6.15, -1.0, 8.15])

    def one(m):
        run = wj.simulate(wj.Body(m1=m), wj.Shoe.hard(), t1=0.05, throw=False)
        return run.status, wj.metrics(run).impact_peak

    status, peak = jax.vmap(one)(m1)
    assert list(np.asarray(status)) == [0, 1, 0]
    peak = np.asarray(peak)
    assert np.isnan(peak[1]) and np.all(np.isfinite(peak[[0, 2]])) and peak[2] > peak[0]


@pytest.mark.slow
def test_step_limit_is_reported():
    with pytest.raises(Exception, match="maximum number of steps|max_steps|maximum number of solver steps"):
        jax.block_until_ready(wj.simulate(wj.Body(), wj.Shoe.hard(), max_steps=5).grf)
    run = wj.simulate(wj.Body(), wj.Shoe.hard(), max_steps=5, throw=False)
    assert int(run.status) == 2 and wj.STATUS[2].startswith("maximum")
    assert np.isnan(float(wj.metrics(run).impact_peak))


CLI_CASES = [
    (["simulate", "--set", "m1=0"], "m1 must be"),
    (["simulate", "--set", "k2=-3"], "k2 must be"),
    (["simulate", "--set", "b=9"], "b must be"),
    (["simulate", "--set", "a=nan"], "a must be"),
    (["simulate", "--set", "m9=1"], "unknown parameter 'm9'"),
    (["simulate", "--set", "m1=abc"], "cannot parse value 'abc'"),
    (["simulate", "--set", "m1"], "expects NAME=VALUE"),
    (["simulate", "--t1", "0"], "t1 must be"),
    (["simulate", "--t1", "-2"], "t1 must be"),
    (["simulate", "--v0", "inf"], "--v0 must be finite"),
    (["simulate", "--v0", "fast"], "--v0 needs a number"),
    (["simulate", "--shoe", "medium"], "invalid choice"),
    (["simulate", "--csv", "/nonexistent-dir/trace.csv"], "does not exist"),
    (["simulate", "--v0", "-0.6"], "v0 must be finite and >= 0 m/s, got -0.6"),
    (["simulate", "--plot", "grf.pdf"], "its name must end in .png"),
    (["pendulum", "--set", "a=0"], "needs a > 0 and v0 > 0"),
    (["sensitivity", "--v0", "-0.5"], "v0 must be finite and >= 0"),
]


def test_cli_checks_every_output_path_before_writing_any(tmp_path):
    trace = tmp_path / "trace.csv"
    assert run_cli(["simulate", "--csv", str(trace), "--plot", str(tmp_path / "nodir" / "g.png")]) == 2
    assert list(tmp_path.iterdir()) == [], "the good path must not be written when another one is bad"


@pytest.mark.slow
def test_cli_solver_failure_names_the_cause(capsys):
    assert run_cli(["simulate", "--set", "k1=1e14", "--set", "c1=1e-9"]) == 1
    err = visible(capsys.readouterr().err)
    assert "maximum number of solver steps" in err and len(err.strip().splitlines()) == 1


def visible(stderr: str) -> str:
    """What a terminal shows of stderr once the command ends: the progress line (redrawn after each
    carriage return and cleared at the end) leaves nothing; each line shows its text after its last
    carriage return."""
    lines = (line.rsplit("\r", 1)[-1] for line in stderr.split("\n"))
    return "\n".join(line for line in lines if line.strip())


def run_cli(argv):
    """main() as the console script runs it: argparse errors exit through SystemExit."""
    try:
        return main(argv)
    except SystemExit as exit_:
        return exit_.code


@pytest.mark.parametrize("argv,match", CLI_CASES)
def test_cli_bad_input_is_one_line_and_nonzero(argv, match, capsys):
    rc = run_cli(argv)
    captured = capsys.readouterr()
    assert rc != 0
    lines = [ln for ln in captured.err.splitlines() if ln.strip()]
    assert len(lines) == 1 and match in lines[0], captured.err
    assert "Traceback" not in captured.err and captured.out == ""


def test_cli_json_keys(capsys):
    assert main(["simulate", "--json", "--set", "m1=8.15"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == set(wj.METRIC_KEYS.values()) | {"units", "inputs"}
    assert out["units"]["impact_peak_N"] == "N" and set(out["units"]) == set(wj.METRIC_KEYS.values())
    inputs = out["inputs"]
    assert inputs["body"]["m1"] == 8.15 and inputs["shoe"] == {n: float(getattr(wj.Shoe.hard(), n)) for n in "abcde"}
    assert (inputs["v0"], inputs["t1"], inputs["area"], inputs["rtol"]) == (0.6, 0.25, 2.0, 1e-7)
    assert inputs["units"]["body"]["m1"] == "kg" and inputs["units"]["t1"] == "s" and inputs["version"]
    assert out["contact_time_s"] is None  # no take-off in 250 ms
    expected = wj.metrics(wj.simulate(wj.Body(m1=8.15), wj.Shoe.hard()))
    assert out["impact_peak_N"] == pytest.approx(float(expected.impact_peak), rel=1e-12)
