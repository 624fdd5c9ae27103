"""A property of the force-plate reader (issue 33): the shipped trial written every way a lab exports it
either reads to the same stances, or is refused in one line; never a silent change of units."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import wobblejax as wj

RATE = 300.0
MASS = 69.0
N_SAMPLES = 1800  # 6 s: about 20 stances


def _original():
    trace = wj.read_force_plate(wj.example_trial(), rate=RATE, vertical="Fy")
    time = np.arange(1, N_SAMPLES + 1, dtype=float)
    fy = trace.force[:N_SAMPLES]
    fx = trace.force[:N_SAMPLES] * 0.1 - 3.0
    return time, fy, fx


TIME, FY, FX = _original()
REFERENCE = wj.stances(wj.ForcePlate(time=(TIME - 1) / RATE, force=FY, rate=RATE), mass=MASS)


def _number(x: float, decimal_comma: bool) -> str:
    text = f"{x:.10g}"
    return text.replace(".", ",") if decimal_comma else text


@st.composite
def exports(draw):
    return {
        "time": draw(st.sampled_from(["index", "s", "ms", "s_named", "ms_named"])),
        "sep": draw(st.sampled_from(["\t", ",", ";", " "])),
        "decimal_comma": draw(st.booleans()),
        "quoted": draw(st.booleans()),
        "trailing": draw(st.booleans()),
        "kilonewtons": draw(st.booleans()),
        "declared_unit": draw(st.sampled_from(["N", "kN"])),
        "negated": draw(st.booleans()),
        "dropped_row": draw(st.one_of(st.none(), st.integers(5, N_SAMPLES - 5))),
        "give_rate": draw(st.booleans()),
    }


def _write(path, e) -> None:
    decimal_comma = e["decimal_comma"] and e["sep"] in ("\t", ";")  # a decimal comma needs another separator
    name = {"index": "Time", "s": "Time", "ms": "Time", "s_named": "time_s", "ms_named": "time_ms"}[e["time"]]
    if e["time"] == "index":
        time = TIME
    elif e["time"].startswith("s"):
        time = (TIME - 1) / RATE
    else:
        time = (TIME - 1) / RATE * 1e3
    scale = 1e-3 if e["kilonewtons"] else 1.0
    fy = FY * scale * (-1 if e["negated"] else 1)
    header = [name, "Fx", "Fy"]
    if e["quoted"]:
        header = [f'"{h}"' for h in header]
    tail = e["sep"] if e["trailing"] and e["sep"] != " " else ""
    lines = [e["sep"].join(header) + tail]
    for k in range(N_SAMPLES):
        if k == e["dropped_row"]:
            continue
        cells = [_number(time[k], decimal_comma), _number(FX[k], decimal_comma), _number(fy[k], decimal_comma)]
        lines.append(e["sep"].join(cells) + tail)
    path.write_text("\n".join(lines) + "\n")


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(export=exports())
def test_every_export_reads_to_the_same_stances_or_is_refused_in_one_line(tmp_path, export):
    path = tmp_path / "trial.txt"
    _write(path, export)
    rate = RATE if export["give_rate"] else None
    try:
        trace = wj.read_force_plate(path, rate=rate, vertical="Fy", unit=export["declared_unit"])
        found = wj.stances(trace, mass=MASS)
    except ValueError as err:
        message = str(err)
        assert "\n" not in message and len(message) < 400, message
        return
    # what was read must be the original: the units right, nothing missing, the sign right
    assert export["kilonewtons"] == (export["declared_unit"] == "kN"), export
    assert export["dropped_row"] is None and not export["negated"], export
    assert len(found) == len(REFERENCE)
    np.testing.assert_allclose(found.metric("contact_time_s"), REFERENCE.metric("contact_time_s"), rtol=0, atol=1e-6)
    np.testing.assert_allclose(found.metric("active_peak_N"), REFERENCE.metric("active_peak_N"), rtol=1e-6)


@pytest.mark.parametrize("time", ["index", "s", "ms"])
def test_the_plain_exports_are_read(tmp_path, time):
    """The property above must not pass by refusing everything: plain exports read."""
    path = tmp_path / "trial.txt"
    e = {"time": time, "sep": "\t", "decimal_comma": False, "quoted": False, "trailing": False,
         "kilonewtons": False, "declared_unit": "N", "negated": False, "dropped_row": None}  # fmt: skip
    _write(path, e)
    found = wj.stances(wj.read_force_plate(path, rate=RATE, vertical="Fy"), mass=MASS)
    assert len(found) == len(REFERENCE) >= 15
