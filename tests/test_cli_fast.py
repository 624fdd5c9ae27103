"""Help, argument errors and bad values answer before jax (or matplotlib) is imported."""

import json
import subprocess
import sys
import types

# Each case runs main() in one fresh process and records the heavy modules imported after it.
_PROBE = r"""
import contextlib, io, json, sys
import wobblejax
heavy = ("jax", "jaxlib", "equinox", "diffrax", "matplotlib", "optax")
out = {"import wobblejax": [m for m in heavy if m in sys.modules]}
from wobblejax.cli import main
for argv in json.loads(sys.argv[1]):
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        try:
            rc = main(argv)
        except SystemExit as exit_:
            rc = exit_.code
    out[" ".join(argv)] = [rc, err.getvalue().strip(), [m for m in heavy if m in sys.modules]]
print(json.dumps(out))
"""

CASES = [
    (["--help"], 0, ""),
    *[([name, "--help"], 0, "") for name in ("simulate", "reproduce", "sensitivity", "sweep", "fit-body",
                                             "pendulum", "fit-shoe")],  # fmt: skip
    (["simulate", "--shoe", "medium"], 2, "invalid choice"),
    (["simulate", "--set", "m1=0"], 2, "m1 must be finite and > 0 kg, got 0"),
    (["simulate", "--set", "q=1"], 2, "unknown parameter 'q'"),
    (["simulate", "--v0", "-0.6"], 2, "v0 must be finite and >= 0 m/s, got -0.6"),
    (["simulate", "--t1", "0"], 2, "--t1 must be at least 0.0001 s"),
    (["simulate", "--plot", "grf.pdf"], 2, "its name must end in .png"),
    (["sensitivity", "--metrics", "peak"], 2, "unknown metric 'peak'"),
    (["sweep", "v0=1:2"], 2, "cannot parse"),
    (["sweep", "b=1,9"], 2, "b must be finite and > 0 and <= 4, got 9"),
    (["pendulum", "--set", "k1=5"], 2, "unknown shoe parameter 'k1'"),
    (["fit-shoe", "no-such-file.csv", "--mass", "8.5"], 2, "no-such-file.csv"),
    (["fit-body", "g.csv", "--free", "k9"], 2, "unknown parameter 'k9'"),
]


def test_help_and_input_errors_import_no_jax(tmp_path):
    argvs = [argv for argv, _, _ in CASES]
    done = subprocess.run([sys.executable, "-c", _PROBE, json.dumps(argvs)], capture_output=True, text=True,
                          cwd=tmp_path, timeout=120)  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    out = json.loads(done.stdout.strip().splitlines()[-1])
    assert out["import wobblejax"] == []
    for argv, rc, message in CASES:
        got_rc, err, heavy = out[" ".join(argv)]
        assert got_rc == rc and message in err, (argv, got_rc, err)
        assert heavy == [], f"wobblejax {' '.join(argv)} imported {heavy}"
        if rc:
            assert len(err.splitlines()) == 1, err


def test_the_package_still_works_through_its_lazy_names():
    import wobblejax as wj

    assert "simulate" in dir(wj) and wj.Body().m1 == 6.15
    assert wj.Body is wj._params.Body  # imported once, then a plain attribute
    try:
        wj.no_such_name  # noqa: B018
    except AttributeError as err:
        assert "no_such_name" in str(err)
    else:
        raise AssertionError("an unknown name must raise AttributeError")


def test_the_public_namespace_is_the_exported_names():
    """``dir(wj)`` and tab completion show what the package exports, not the modules it uses itself
    (its own submodules, e.g. ``wobblejax.cli`` once imported, are attributes of any package)."""
    import wobblejax as wj
    import wobblejax.cli  # noqa: F401  (as another test in this process may have)

    def submodule(name):
        value = getattr(wj, name)
        return isinstance(value, types.ModuleType) and value.__name__ == f"wobblejax.{name}"

    public = {n for n in dir(wj) if not n.startswith("_") and not submodule(n)}
    assert public == set(wj.__all__), sorted(public ^ set(wj.__all__))
