"""Studies: many force-plate trials times the models the package can fit, one task per (trial, model).

A task is a plain function of plain data (:func:`run_task`: a file's path and content hash, numbers,
names). It reads the trial, finds its stances (after the zero-lag low-pass the metrics are read from),
fits the model on ``fit`` stances spread over the trial and scores it on ``heldout`` others between them
that the fit did not see, as ``wobblejax compare`` does (:func:`wobblejax._compare.score_model`; the
scores are defined there):

- ``r2``, ``heldout_r2``, ``heldout_r2_worst``: R^2 of the fit over its stances' windows (touchdown to
  the active peak), and on the held-out stances (pooled, and the worst one);
- ``impact_peak_error``: the model's mean impact peak on the held-out stances against the filtered
  measured stances' (relative), empty where either has none;
- ``pinned`` of ``shared``: the shared parameters whose 95% interval lies within a factor 2;
- ``converged``, ``reason``, ``wall_time_s`` (s).

The tasks run on Dask (``wobblejax._dask``: a LocalCluster of worker processes, or a running cluster by
its address); each result lands in ``out/tasks/`` as one JSON file, written atomically by the client as
the task finishes, with the fingerprint of its inputs (the file's SHA-256, the model, the options, the
package version). ``resume=True`` computes only the tasks whose file is missing, failed or stale. A task
that fails (an unreadable file, a fit that raises) is recorded with its one-line error; the others go on.
At the end ``out/study.csv`` (one row per trial and model) and ``out/study.png`` are written atomically.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from . import __version__, _dask
from ._atomic import atomic_path, json_safe
from ._names import BUILTIN_MODELS
from ._plot import save_figure
from ._plot.study import plot_study

#: The models a study can name: the package's registered ones (``wobblejax.models.MODELS``), each fitted
#: with its own default free parameters (``Model.free_default``).
MODELS = BUILTIN_MODELS
DEFAULT_MODELS = ("liu_nigg_2000",)

#: How much each task fits: stances spread over the trial, alternately fitted and held out; the screen,
#: the starts and the iterations of :func:`wobblejax.fit_stances`. ``QUICK``: for tests and trials runs.
FULL = {"fit": 10, "heldout": 10, "screen": 2048, "starts": 3, "max_iter": 60, "seed": 0}
QUICK = {"fit": 3, "heldout": 2, "screen": 16, "starts": 1, "max_iter": 10, "seed": 0}
TASKS = "tasks"  # the folder of the task results inside ``out``
TABLE, FIGURE = "study.csv", "study.png"
FORMAT = "wobblejax-study-2"  # 2: the scores of wobblejax compare, held-out impact peaks
COLUMNS = ("trial", "model", "status", "error", "r2", "heldout_r2", "heldout_r2_worst", "impact_peak_error",
           "measured_impact_peak_N", "model_impact_peak_N", "pinned", "shared", "poorly_determined", "converged",
           "reason", "heldout_converged", "fitted_stances", "heldout_stances", "n_stances", "wall_time_s",
           "file", "fingerprint")  # fmt: skip
#: The columns that are scores of the fit (compared between runs; not the wall time, not the file path).
SCORES = ("r2", "heldout_r2", "heldout_r2_worst", "impact_peak_error", "measured_impact_peak_N",
          "model_impact_peak_N", "pinned", "shared", "poorly_determined", "converged", "reason",
          "heldout_converged", "fitted_stances", "heldout_stances", "n_stances")  # fmt: skip


def check_models(models: Sequence[str]) -> tuple[str, ...]:
    """The models named, in order, repeats dropped; ValueError (one line) for an unknown one."""
    models = tuple(dict.fromkeys(models))
    unknown = [m for m in models if m not in MODELS]
    if unknown or not models:
        what = f"unknown model {unknown[0]!r}" if unknown else "no model named"
        raise ValueError(f"{what} (known: {', '.join(MODELS)})")
    return models


def file_hash(path: str | os.PathLike) -> str:
    """SHA-256 (hex) of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def fingerprint(spec: Mapping) -> str:
    """What a task computes: every field of its spec but the file's path (its content hash stands for it)."""
    text = json.dumps({k: v for k, v in spec.items() if k != "file"}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def task_spec(path, model: str, *, rate, vertical, mass, lowpass, settings: Mapping) -> dict:
    """The plain data of one task (see :func:`run_task`)."""

    return {"file": str(Path(path).absolute()), "sha256": file_hash(path), "trial": Path(path).stem, "model": model,
            "rate_hz": rate, "vertical": vertical, "mass_kg": mass,
            "lowpass_hz": lowpass, "settings": dict(settings),
            "version": __version__, "format": FORMAT}  # fmt: skip


def run_task(spec: Mapping) -> dict:
    """One (trial, model) task: read, find the stances, fit, score (the module docstring). Never raises for a
    bad trial or a failing fit: the result's ``status`` is ``"failed"`` with its one-line ``error``.

    Returns the spec's fields with ``fingerprint``, ``status``, ``error`` and the scores."""

    _dask.configure_worker()
    t0 = time.perf_counter()
    out = {**spec, "fingerprint": fingerprint(spec), "status": "ok", "error": ""}
    try:
        out.update(_score(spec))
    except Exception as err:  # a task's failure is its result; the study goes on
        text = " ".join(str(err).split()) or type(err).__name__
        out.update(status="failed", error=f"{type(err).__name__}: {text}"[:500])
    out["wall_time_s"] = time.perf_counter() - t0
    return out


def _score(spec: Mapping) -> dict:
    import wobblejax as wj

    # The fits (jax, diffrax) only here: the command line's parser reads MODELS from this module.
    from ._compare import score_model, split

    if file_hash(spec["file"]) != spec["sha256"]:
        raise ValueError(f"{spec['file']}: the file this worker reads differs from the one the study was given "
                         "(give the workers the same files, on a shared disk)")  # fmt: skip
    s = spec["settings"]
    kg = spec["mass_kg"]
    trace = wj.read_force_plate(spec["file"], rate=spec["rate_hz"], vertical=spec["vertical"], body_mass=kg)
    stances = wj.stances(trace, mass=kg, lowpass=spec["lowpass_hz"])
    fitted, held = split(stances, s["fit"], s["heldout"])
    score = score_model(stances, spec["model"], fitted, held, mass=kg, settings=s)
    return {
        "r2": score.r2_fit,
        "heldout_r2": score.r2_heldout,
        "heldout_r2_worst": float(np.min(score.heldout.r2_per_stance)),
        "heldout_converged": score.heldout_converged,
        "impact_peak_error": score.impact_peak_error_rel,
        "measured_impact_peak_N": score.measured_impact_peak_N,
        "model_impact_peak_N": score.model_impact_peak_N,
        "shared": len(score.shared),
        "pinned": score.pinned,
        "poorly_determined": " ".join(n for n in score.shared if n not in score.pinned_names),
        "converged": score.converged,
        "reason": score.reason,
        "fitted_stances": " ".join(str(k + 1) for k in fitted),
        "heldout_stances": " ".join(str(k + 1) for k in held),
        "n_stances": len(stances),
        "values": dict(score.values),
    }


@dataclasses.dataclass(frozen=True)
class StudyResult:
    """What :func:`study` did: ``rows`` (one dict per trial and model, the ``COLUMNS``, in the order of
    the files and models given), ``computed`` and ``reused`` (task counts), ``failed`` (failed tasks),
    ``table`` and ``figure`` (the paths written)."""

    rows: list[dict]
    computed: int
    reused: int
    failed: int
    table: Path
    figure: Path


def study(
    files: Sequence[str | os.PathLike],
    *,
    rate: float | None,
    vertical: str | None,
    mass: float | None = None,
    masses: Mapping[str, float] | None = None,
    models: Sequence[str] = DEFAULT_MODELS,
    lowpass: float | None = 50.0,
    out: str | os.PathLike,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    quick: bool = False,
    progress: bool = True,
) -> StudyResult:
    """Fit every model to every trial, one Dask task each (see the module docstring).

    Args:
        files: force-plate files (each a trial; their base names must differ: they name the results).
        rate: sampling rate (Hz) where the time column counts samples; ``vertical``: the force column.
        mass: one body mass (kg) for every trial, or ``masses``: file (as given, or its base name) -> kg.
        models: registered model names (``MODELS``).
        lowpass: cutoff (Hz) of the zero-lag low-pass the stances' metrics are read after; None: raw.
        out: the study folder (``out/tasks/*.json``, ``out/study.csv``, ``out/study.png``).
        workers: worker processes of a LocalCluster on this machine (default: the cores), or
            ``scheduler``: the address of a running Dask scheduler (``tcp://host:8786``).
        resume: reuse the results in ``out`` that are current (same fingerprint, not failed).
        quick: the ``QUICK`` settings (few stances, a small screen, 1 start) instead of ``FULL``.
        progress: one bar over the tasks on stderr.

    Raises:
        ValueError: one line, before any work: an unknown model, a missing file or mass, clashing base
            names, an ``out`` that is not a folder of a study; without the ``study`` extra, ImportError.
    """
    models = check_models(models)
    tasks = _plan(files, rate=rate, vertical=vertical, mass=mass, masses=masses, models=models, lowpass=lowpass,
                  settings=QUICK if quick else FULL)  # fmt: skip
    out = _check_out(out)

    _dask.require()  # before anything is written: without the extra, one line naming it
    done = _current(out, tasks) if resume else {}
    todo = {name: spec for name, spec in tasks.items() if name not in done}
    results = dict(done)
    if todo:
        with _dask.client(workers=workers, scheduler=scheduler) as client:
            _make(out / TASKS)
            for name, result in _dask.map_tasks(client, run_task, todo, progress=progress, label="study"):
                _write_json(out / TASKS / f"{name}.json", result)
                results[name] = result
    rows = [_row(results[name]) for name in tasks]

    _make(out)
    table, figure = out / TABLE, out / FIGURE
    _write_table(table, rows)

    save_figure(plot_study(rows), figure)
    failed = sum(r["status"] != "ok" for r in rows)
    return StudyResult(rows=rows, computed=len(todo), reused=len(done), failed=failed, table=table, figure=figure)


def _plan(files, *, rate, vertical, mass, masses, models, lowpass, settings) -> dict[str, dict]:
    """Task name (``trial.model``) -> spec, trials in the order given, then models; every input checked."""
    if not files:
        raise ValueError("give at least one force-plate file")
    if (mass is None) == (masses is None):
        raise ValueError("give the body mass: one for every trial (mass) or a table of them (masses), not both")
    stems = {}
    for f in files:
        path = Path(f)
        if not path.is_file():
            raise ValueError(f"{f}: no such file")
        if path.stem in stems and stems[path.stem] != path.absolute():
            raise ValueError(f"{stems[path.stem]} and {f} share the base name {path.stem!r}, which names the results")
        stems[path.stem] = path.absolute()
    tasks = {}
    for f in dict.fromkeys(str(f) for f in files):
        kg = mass if masses is None else _mass_of(f, masses)
        if not (kg is not None and math.isfinite(kg) and kg > 0):
            raise ValueError(f"{f}: the body mass must be > 0 kg, got {kg!r}")
        for model in models:
            spec = task_spec(f, model, rate=rate, vertical=vertical, mass=float(kg), lowpass=lowpass, settings=settings)
            tasks[f"{spec['trial']}.{model}"] = spec
    return tasks


def _mass_of(file: str, masses: Mapping[str, float]) -> float:
    if file in masses:
        return masses[file]
    base = Path(file).name
    hits = [kg for name, kg in masses.items() if Path(name).name == base]
    if len(hits) != 1:
        raise ValueError(f"{file}: {'no' if not hits else 'more than one'} mass for it in the masses table "
                         f"({len(masses)} rows; a file is named as given or by its base name)")  # fmt: skip
    return hits[0]


def read_masses(path: str | os.PathLike) -> dict[str, float]:
    """A masses table: CSV with the columns ``file,mass_kg`` (kg); ValueError (one line) where it is not one."""
    import csv

    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        if reader.fieldnames is None or not {"file", "mass_kg"} <= {n.strip() for n in reader.fieldnames}:
            raise ValueError(f"{path}: a masses table needs the columns file,mass_kg")
        out = {}
        for line, row in enumerate(reader, start=2):
            row = {k.strip(): (v or "").strip() for k, v in row.items() if k}
            try:
                kg = float(row["mass_kg"])
            except ValueError:
                raise ValueError(f"{path}, line {line}: mass_kg {row['mass_kg']!r} is not a number") from None
            if not (math.isfinite(kg) and kg > 0):
                raise ValueError(f"{path}, line {line}: mass_kg must be > 0 kg, got {row['mass_kg']}")
            if row["file"] in out:
                raise ValueError(f"{path}, line {line}: {row['file']} is given twice")
            out[row["file"]] = kg
    if not out:
        raise ValueError(f"{path}: the masses table has no rows")
    return out


def _own(name: str) -> bool:
    return name in (TABLE, FIGURE, TASKS)


def _check_out(out) -> Path:
    """Refuse ``out`` (one line) where it is a file, holds what a study does not write, or cannot be made."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"out {out}: exists and is not a directory")
    if out.is_dir():
        foreign = sorted(p.name for p in out.iterdir() if not _own(p.name) and not p.name.startswith("."))
        if foreign:
            raise ValueError(f"out {out}: holds files that are not a wobblejax study ({', '.join(foreign[:3])}); "
                             "choose a new or empty folder")  # fmt: skip
    parent = next((p for p in out.absolute().parents if p.exists()), Path("/"))
    if not (out.is_dir() or (parent.is_dir() and os.access(parent, os.W_OK))):
        raise ValueError(f"out {out}: {parent} is not a writable directory")
    return out


def _make(folder: Path) -> None:
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ValueError(f"out {folder.parent}: {err.strerror or err}") from None


def _current(out: Path, tasks: Mapping[str, dict]) -> dict[str, dict]:
    """The stored results that are current: same fingerprint, not failed (unreadable files count as missing)."""
    done = {}
    for name, spec in tasks.items():
        try:
            stored = json.loads((out / TASKS / f"{name}.json").read_text())
        except (OSError, ValueError):
            continue
        if stored.get("fingerprint") == fingerprint(spec) and stored.get("status") == "ok":
            done[name] = {**stored, "file": spec["file"]}
    return done


def _write_json(path: Path, result: Mapping) -> None:
    with atomic_path(path, fsync=True) as tmp:
        tmp.write_text(json.dumps(json_safe(dict(result)), indent=2, allow_nan=False))


def _row(result: Mapping) -> dict:
    return {c: result.get(c) for c in COLUMNS}


def _write_table(path: Path, rows: Sequence[Mapping]) -> None:
    """One CSV row per trial and model (``COLUMNS``; empty where a score does not exist), atomically."""
    import csv

    def cell(v):
        if v is None or (isinstance(v, float) and not math.isfinite(v)):
            return ""
        return repr(v) if isinstance(v, float) else str(v)

    with atomic_path(path, fsync=True) as tmp, open(tmp, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(COLUMNS)
        for row in rows:
            writer.writerow([cell(row.get(c)) for c in COLUMNS])
