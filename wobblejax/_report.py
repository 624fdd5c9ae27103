"""``wobblejax reproduce``'s report: the paper's experiments (``_reproduce``) rerun and written, with
their figures (``_plot.paper``), into a report folder."""

from __future__ import annotations

import datetime
import os
import platform
from collections.abc import Callable
from pathlib import Path

import jax

from . import __version__
from ._atomic import check_report_folder, report_folder
from ._plot.paper import save_figures
from ._reproduce import T1, V0, Results, claims_table, family_table, results_discussion, run_experiments


def write_report(r: Results, out: str | os.PathLike = "wobblejax-report") -> Path:
    """Write report.md and one PNG per panel into ``out``, atomically (a failed run leaves no half report)."""
    with report_folder(out, is_report_file) as tmp:
        files = save_figures(r, tmp)
        parts = [
            "# Liu & Nigg (2000) reproduced with wobblejax",
            "",
            f"Generated {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC by `wobblejax reproduce` "
            f"(wobblejax {_version()}, jax {jax.__version__}, {platform.machine()} {platform.system()}, "
            f"{os.cpu_count()} CPUs) in {r.elapsed_s:.1f} s. Body: Table 1; shoes: Table 2; A_c = 2; "
            f"touchdown at v0 = {V0} m/s with all masses at x = 0; {1e3 * T1:.0f} ms simulated.",
            "",
            "## Published numbers beside the model's",
            "",
            claims_table(r.claims),
            "",
            "## What the differences could mean",
            "",
            results_discussion(r),
            "",
            "## Fig. 2",
            "",
            f"![Fig. 2a]({files['fig2a']})",
            "",
            f"![Fig. 2b]({files['fig2b']})",
            "",
        ]
        for key, fam in r.families.items():
            held = f" ({fam.held})" if fam.held else ""
            parts += [f"## Fig. {key[3:]}: {fam.label}{held}", "", f"![{key}]({files[key]})", "", family_table(fam),
                      ""]  # fmt: skip
        (tmp / "report.md").write_text("\n".join(parts))
    return Path(out)


def check_output_dir(out: str | os.PathLike) -> None:
    """Fail before any work if ``out`` cannot become a report folder (``check_report_folder``)."""
    check_report_folder(out, is_report_file)


def is_report_file(name: str) -> bool:
    """A file of the paper's report: report.md and its figures (fig*.png)."""
    return name == "report.md" or (name.startswith("fig") and name.endswith(".png"))


def _version() -> str:
    return __version__


def reproduce(out: str | os.PathLike = "wobblejax-report", progress: Callable[[str], None] = lambda s: None) -> Results:
    """Rerun the paper (sections 2, 3) and write the report into ``out``; returns the results."""
    check_output_dir(out)
    results = run_experiments(progress)
    write_report(results, out)
    return results
