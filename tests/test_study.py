"""Studies (issue 32): trials x models as Dask tasks, their records, resume, failures, clusters.

The slow tests share one LocalCluster of 2 worker processes (started as ``wj.study`` starts its own) and
one reference study: the shipped trial (and, where ``/work/shared/data/rbds`` exists, runner 2 at
2.5 m/s) times the 2 models, quick, on ``workers=2``; the cluster tests (scheduler, kill) study the
shipped trial and compare with its rows. Tables are compared on the scores (``SCORES``),
never the wall times; the scores are written as ``repr`` of the floats, so equal strings are equal bits.
"""

from __future__ import annotations

import csv
import json
import logging
import os
import shutil
import signal
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import wobblejax as wj
from wobblejax import _dask, _study
from wobblejax.cli import main

MODELS = ("liu_nigg_2000", "liu_nigg_2000_lower_velocity")  # two of the family: the clusters' tests, not the models
SHARED = Path("/work/shared/data/rbds")
TRIAL = wj.example_trial()  # runner 8 at 3.5 m/s, 69 kg
OPTIONS = {"rate": 300.0, "vertical": "Fy", "quick": True, "progress": False}


def trials() -> tuple[list[Path], dict[str, float]]:
    """The shipped trial always; runner 2 at 2.5 m/s (80 kg) too where the shared data are here."""
    files, masses = [TRIAL], {TRIAL.name: 69.0}
    if (SHARED / "RBDS002runT25forces.txt").exists():
        files.append(SHARED / "RBDS002runT25forces.txt")
        masses["RBDS002runT25forces.txt"] = 80.0
    return files, masses


def table_scores(path, trial: str | None = None) -> list[dict]:
    """Trial, model, status and the score columns of a study.csv (of one ``trial``), as the strings written."""
    with open(path, newline="") as fh:
        rows = [{k: row[k] for k in ("trial", "model", "status") + _study.SCORES} for row in csv.DictReader(fh)]
    return [r for r in rows if trial is None or r["trial"] == trial]


@pytest.fixture(scope="module")
def dask_tmp(tmp_path_factory):
    import dask

    where = tmp_path_factory.mktemp("dask")
    with dask.config.set({"temporary-directory": str(where)}):
        yield where


@pytest.fixture(scope="module")
def reference(tmp_path_factory, dask_tmp):
    """The uninterrupted quick study, on a LocalCluster of 2 worker processes of its own."""
    files, masses = trials()
    out = tmp_path_factory.mktemp("reference") / "study"
    result = wj.study(files, masses=masses, models=MODELS, out=out, workers=2, **OPTIONS)
    return result


@pytest.fixture(scope="module")
def cluster(dask_tmp):
    """A LocalCluster of 2 worker processes with the workers' settings of ``wj.study``."""
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, env=_dask.worker_env(),
                      dashboard_address=None, silence_logs=logging.ERROR) as c:  # fmt: skip
        with Client(c) as client:
            _dask.pin_workers(client)  # as wj.study pins its own
        yield c


@pytest.mark.slow
@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="pinning needs Linux's sched_setaffinity")
def test_local_workers_are_pinned_to_disjoint_cores_every_thread(cluster):
    from distributed import Client

    def affinities():  # defined here: pickled by value, as the workers cannot import the tests
        import os

        return [sorted(os.sched_getaffinity(int(t))) for t in os.listdir("/proc/self/task")]

    with Client(cluster) as client:
        per_worker = list(client.run(affinities).values())
    cores = [set().union(*map(set, threads)) for threads in per_worker]
    assert all(len({tuple(t) for t in threads}) == 1 for threads in per_worker), per_worker  # every thread alike
    if len(os.sched_getaffinity(0)) >= 2:
        assert not cores[0] & cores[1] and all(cores), cores


def test_worker_cores_shares_the_cores_equally_and_pins_nothing_it_cannot(monkeypatch):
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1, 2, 3}, raising=False)
    monkeypatch.setattr(os, "sched_setaffinity", lambda pid, cores: None, raising=False)
    assert _dask.worker_cores(2) == [[0, 1], [2, 3]]
    assert _dask.worker_cores(3) == [[0], [1], [2]]
    assert _dask.worker_cores(1) is None and _dask.worker_cores(5) is None
    monkeypatch.setenv("WOBBLEJAX_PIN_WORKERS", "0")
    assert _dask.worker_cores(2) is None


# ------------------------------------------------------------------ fast: input, records, bookkeeping


def test_workers_cache_is_keyed_by_cpu_kind_whether_or_not_the_folder_was_given(monkeypatch, tmp_path):
    """A LocalCluster's workers are given the keyed folder; a worker started by hand with
    ``WOBBLEJAX_CACHE_DIR`` set keys it too (it used the folder unkeyed, apart from the LocalCluster's)."""
    key = f"cpu-{_dask.cpu_key()}"
    monkeypatch.setattr(_dask, "cache_dir", lambda: tmp_path)
    assert _dask.worker_cache_dir() == tmp_path / key
    assert _dask.worker_env()["WOBBLEJAX_CACHE_DIR"] == str(tmp_path / key)
    monkeypatch.setattr(_dask, "cache_dir", lambda: tmp_path / key)
    assert _dask.worker_cache_dir() == tmp_path / key
    monkeypatch.setattr(_dask, "cache_dir", lambda: None)
    assert _dask.worker_cache_dir() is None and "WOBBLEJAX_CACHE_DIR" not in _dask.worker_env()


def test_unknown_model_is_one_line_exit_2_and_nothing_written(tmp_path, capsys):
    out = tmp_path / "study"
    code = main(["study", str(TRIAL), "--rate", "300", "--vertical", "Fy", "--mass", "69", "--models", "liu_nigg_2000",
                 "no_such_model", "--out", str(out)])  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and "no_such_model" in err
    assert all(name in err for name in MODELS)
    assert not out.exists()


def test_help_and_a_bad_model_answer_before_jax_is_imported(tmp_path):
    from test_cli_fast import _PROBE

    argvs = [["study", "--help"], ["study", str(TRIAL), "--mass", "69", "--models", "nope", "--out", "o"]]
    done = subprocess.run([sys.executable, "-c", _PROBE, json.dumps(argvs)], capture_output=True, text=True,
                          cwd=tmp_path, timeout=120)  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    out = json.loads(done.stdout.strip().splitlines()[-1])
    assert out["study --help"] == [0, "", []]
    rc, err, heavy = out[" ".join(argvs[1])]
    assert rc == 2 and "unknown model 'nope'" in err and heavy == []
    assert not (tmp_path / "o").exists()


def test_bad_masses_table_and_missing_mass_exit_2(tmp_path, capsys):
    table = tmp_path / "masses.csv"
    table.write_text("file,kg\nx,70\n")
    out = tmp_path / "study"
    code = main(["study", str(TRIAL), "--rate", "300", "--vertical", "Fy", "--masses", str(table), "--out", str(out)])
    assert code == 2 and "file,mass_kg" in capsys.readouterr().err
    table.write_text("file,mass_kg\nother.txt,70\n")
    code = main(["study", str(TRIAL), "--rate", "300", "--vertical", "Fy", "--masses", str(table), "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "no mass" in err
    assert not out.exists()


def test_masses_table_matches_a_file_as_given_or_by_its_base_name(tmp_path):
    table = tmp_path / "masses.csv"
    table.write_text(f"file,mass_kg\n{TRIAL.name},69.5\n/elsewhere/RBDS002runT25forces.txt, 80\n")
    masses = _study.read_masses(table)
    assert masses[TRIAL.name] == 69.5
    assert _study._mass_of(str(TRIAL), masses) == 69.5
    assert _study._mass_of("/data/RBDS002runT25forces.txt", masses) == 80.0


def test_without_dask_the_error_names_the_extra(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed raises ImportError
    out = tmp_path / "study"
    code = main(["study", str(TRIAL), "--rate", "300", "--vertical", "Fy", "--mass", "69", "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "wobblejax[study]" in err
    assert not out.exists()


def test_fingerprint_follows_the_content_and_options_not_the_path(tmp_path):
    copy = tmp_path / TRIAL.name
    shutil.copy(TRIAL, copy)
    spec = lambda path, **kw: _study.task_spec(path, "liu_nigg_2000", **{"rate": 300.0, "vertical": "Fy", "mass": 69.0,  # noqa: E731
                                                "lowpass": 50.0, "settings": _study.QUICK, **kw})  # fmt: skip
    base = _study.fingerprint(spec(TRIAL))
    assert _study.fingerprint(spec(copy)) == base  # the same bytes elsewhere
    assert _study.fingerprint(spec(TRIAL, mass=70.0)) != base
    assert _study.fingerprint(spec(TRIAL, lowpass=40.0)) != base
    assert _study.fingerprint(spec(TRIAL, settings=_study.FULL)) != base
    with open(copy, "a") as fh:
        fh.write("\n")
    assert _study.fingerprint(spec(copy)) != base


def test_table_and_figure_of_rows_with_a_failure(tmp_path):
    ok = {c: None for c in _study.COLUMNS} | {"trial": "a", "model": MODELS[0], "status": "ok", "r2": 0.9,
                                              "heldout_r2": 0.85, "impact_peak_error": -0.1, "pinned": 3, "shared": 7}
    failed = {c: None for c in _study.COLUMNS} | {"trial": "b", "model": MODELS[0], "status": "failed",
                                                  "error": "ValueError: no stance"}  # fmt: skip
    _study._write_table(tmp_path / "t.csv", [ok, failed])
    rows = list(csv.DictReader(open(tmp_path / "t.csv")))
    assert [r["status"] for r in rows] == ["ok", "failed"]
    assert float(rows[0]["heldout_r2"]) == 0.85 and rows[1]["heldout_r2"] == ""
    assert rows[1]["error"] == "ValueError: no stance"
    from wobblejax._plot import save_figure
    from wobblejax._plot.study import plot_study

    save_figure(plot_study([ok, failed]), tmp_path / "t.png")
    assert (tmp_path / "t.png").read_bytes()[:4] == b"\x89PNG"


# ------------------------------------------------------------------ slow: the fits and the clusters


@pytest.mark.slow
def test_the_heldout_score_is_the_stance_fit_with_every_shared_parameter_fixed():
    trace = wj.read_force_plate(TRIAL, rate=300.0, vertical="Fy", body_mass=69.0)
    stances = wj.stances(trace, mass=69.0)
    fit = wj.fit_stances(stances, mass=69.0, which=[10, 30], screen=16, starts=1, max_iter=10)
    own = wj.score_heldout(fit, stances, fit.stances_used)
    # the shared parameters at the fit's values, v0_k and dt_k fitted again: at least the fit's own R^2
    assert fit.r2 - 1e-6 <= own.r2 < 1.0
    held = [20, 40]
    scored = wj.score_heldout(fit, stances, held)
    assert len(scored.r2_per_stance) == 2 and 0.0 < scored.r2 < 1.0 and scored.converged
    # the same score through the public fit: fit_stances on the held-out stances with nothing shared free
    # (its own start: every v0 at the given one, every offset 2 ms)
    check = wj.fit_stances(stances, body=fit.body, shoe=fit.shoe, mass=69.0, free=(), which=held, screen=0,
                           v0=float(np.median(fit.v0)), max_iter=100)  # fmt: skip
    assert check.result.converged
    assert abs(check.r2 - scored.r2) < 1e-6
    # both fits stop at a Gauss-Newton step below 0.01 standard deviations (fit_stances' stol), from their own
    # starts: their touchdowns agree to a small fraction of their uncertainty, not to rounding
    np.testing.assert_allclose(scored.v0, check.v0, rtol=1e-3)
    np.testing.assert_allclose(scored.dt, check.dt, rtol=1e-3, atol=1e-5)  # 10 us: a 330th of a 300 Hz sample


@pytest.mark.slow
def test_local_cluster_study_of_trials_times_models(reference):
    files, _ = trials()
    assert reference.computed == len(files) * len(MODELS) and reference.reused == 0 and reference.failed == 0
    out = reference.table.parent
    assert [(r["trial"], r["model"]) for r in reference.rows] == [(f.stem, m) for f in files for m in MODELS]
    for row in reference.rows:
        assert row["status"] == "ok", row["error"]
        assert 0.0 < row["r2"] <= 1.0 and row["heldout_r2"] < 1.0
        assert row["fitted_stances"] and row["heldout_stances"]
        assert not set(row["fitted_stances"].split()) & set(row["heldout_stances"].split())
        assert row["shared"] == len(wj.get_model(row["model"]).free_default())
        assert 0 <= row["pinned"] <= row["shared"]
        stored = json.loads((out / "tasks" / f"{row['trial']}.{row['model']}.json").read_text())
        assert stored["fingerprint"] == row["fingerprint"] and stored["sha256"] == _study.file_hash(row["file"])
    assert table_scores(reference.table) == [{k: ("" if r[k] is None else repr(r[k]) if isinstance(r[k], float)
                                              else str(r[k])) for k in ("trial", "model", "status") + _study.SCORES}
                                             for r in reference.rows]  # fmt: skip
    assert reference.figure.read_bytes()[:4] == b"\x89PNG"
    assert sorted(p.name for p in out.iterdir()) == ["study.csv", "study.png", "tasks"]


@pytest.mark.slow
def test_resume_recomputes_nothing_unchanged_and_a_task_whose_inputs_changed(reference, cluster, tmp_path):
    out = tmp_path / "study"
    shutil.copytree(reference.table.parent, out)
    files, masses = trials()
    stamps = {p.name: p.stat().st_mtime_ns for p in (out / "tasks").iterdir()}
    again = wj.study(files, masses=masses, models=MODELS, out=out, scheduler=cluster.scheduler_address, resume=True,
                     **OPTIONS)  # fmt: skip
    assert again.computed == 0 and again.reused == len(reference.rows)
    assert {p.name: p.stat().st_mtime_ns for p in (out / "tasks").iterdir()} == stamps
    assert table_scores(again.table) == table_scores(reference.table)
    # a stale record (another fingerprint: other inputs or another version) is computed again, alone
    stale = out / "tasks" / f"{TRIAL.stem}.{MODELS[1]}.json"
    stale.write_text(json.dumps({**json.loads(stale.read_text()), "fingerprint": "older"}))
    again = wj.study(files, masses=masses, models=MODELS, out=out, scheduler=cluster.scheduler_address, resume=True,
                     **OPTIONS)  # fmt: skip
    assert again.computed == 1 and again.reused == len(reference.rows) - 1
    assert table_scores(again.table) == table_scores(reference.table)
    # an input changed (the mass of the shipped trial): its task is computed, with the new inputs
    changed = wj.study([TRIAL], mass=70.0, models=MODELS[:1], out=out, scheduler=cluster.scheduler_address,
                       resume=True, **OPTIONS)  # fmt: skip
    assert changed.computed == 1 and changed.reused == 0 and changed.rows[0]["status"] == "ok"
    record = json.loads((out / "tasks" / f"{TRIAL.stem}.{MODELS[0]}.json").read_text())
    assert record["mass_kg"] == 70.0 and record["fingerprint"] != reference.rows[0]["fingerprint"]


@pytest.mark.slow
def test_a_failing_task_is_recorded_and_the_others_finish(reference, cluster, tmp_path, capsys):
    bad = tmp_path / "broken.txt"
    bad.write_text("Time\tFy\n1\tnot a number\n2\t3\n")
    out = tmp_path / "study"
    code = main(["study", str(TRIAL), str(bad), "--rate", "300", "--vertical", "Fy", "--mass", "69", "--models",
                 MODELS[0], "--out", str(out), "--scheduler", cluster.scheduler_address, "--quick", "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1
    assert len(err) == 1 and "broken" in err[0] and "error" in err[0]
    rows = {r["trial"]: r for r in csv.DictReader(open(out / "study.csv"))}
    assert rows["broken"]["status"] == "failed" and rows["broken"]["error"] and "\n" not in rows["broken"]["error"]
    assert json.loads((out / "tasks" / f"broken.{MODELS[0]}.json").read_text())["status"] == "failed"
    good = [r for r in table_scores(out / "study.csv") if r["status"] == "ok"]
    assert good == table_scores(reference.table, TRIAL.stem)[:1]  # the good one, as in the reference


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(proc: subprocess.Popen) -> None:
    """End a process group this test started: SIGTERM, then SIGKILL after 20 s."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(20)


@pytest.mark.slow
def test_scheduler_and_workers_started_by_hand_give_the_local_table(reference, tmp_path):
    bin_dir = Path(sys.executable).parent
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}  # the workers' own settings apply
    env.update(DASK_TEMPORARY_DIRECTORY=str(tmp_path / "dask"), TMPDIR=str(tmp_path))
    address = f"tcp://127.0.0.1:{_free_port()}"
    log = open(tmp_path / "dask.log", "w")
    procs = []
    try:
        procs.append(subprocess.Popen([bin_dir / "dask", "scheduler", "--host", "127.0.0.1", "--port",
                                       address.rsplit(":", 1)[1], "--no-dashboard"], env=env, stdout=log, stderr=log,
                                      start_new_session=True))  # fmt: skip
        procs.append(subprocess.Popen([bin_dir / "dask", "worker", address, "--nworkers", "2", "--nthreads", "1",
                                       "--no-dashboard", "--local-directory", str(tmp_path / "workers")], env=env,
                                      stdout=log, stderr=log, start_new_session=True))  # fmt: skip
        table = tmp_path / "masses.csv"
        table.write_text(f"file,mass_kg\n{TRIAL.name},69\n")
        out = tmp_path / "study"
        run = subprocess.run([bin_dir / "wobblejax", "study", str(TRIAL), "--rate", "300", "--vertical", "Fy",
                              "--masses", str(table), "--models", *MODELS, "--out", str(out), "--scheduler", address,
                              "--quick", "--no-progress"], env=env, capture_output=True, text=True, timeout=1800)
        assert run.returncode == 0, run.stderr[-2000:]
        assert table_scores(out / "study.csv") == table_scores(reference.table, TRIAL.stem)
    finally:
        for proc in reversed(procs):
            _stop(proc)
        log.close()


@pytest.mark.slow
def test_a_worker_killed_mid_study_costs_its_task_only(reference, cluster, tmp_path):
    """kill -9 of a worker while it holds a study task: the task is run again elsewhere, the table is the
    uninterrupted run's, one result per task. The worker kills itself (a worker plugin, once across the
    cluster) as its first study task starts executing, so the kill lands inside a task whatever the
    tasks' lengths (a warm task can take 0.4 s: a kill timed from outside can miss every task)."""
    from distributed import Client, WorkerPlugin

    flag = tmp_path / "killed.pid"

    class KillAtFirstStudyTask(WorkerPlugin):
        name = "kill-at-first-study-task"

        def transition(self, key, start, finish, **kwargs):
            if finish != "executing" or not str(key).startswith("study-"):
                return
            try:
                fd = os.open(flag, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:  # one kill across the cluster (the nanny's new worker gets the plugin too)
                return
            os.write(fd, str(os.getpid()).encode())
            os.close(fd)
            os.kill(os.getpid(), signal.SIGKILL)

    out = tmp_path / "study"
    with Client(cluster) as client:
        client.register_plugin(KillAtFirstStudyTask())
        try:
            result = wj.study([TRIAL], mass=69.0, models=MODELS, out=out, scheduler=cluster.scheduler_address,
                              **OPTIONS)  # fmt: skip
        finally:
            client.unregister_worker_plugin(KillAtFirstStudyTask.name)
        assert flag.exists(), "no worker was killed: no study task ever started executing"
        assert int(flag.read_text()) not in client.run(os.getpid).values()  # the victim is gone
    assert result.failed == 0 and result.computed == len(MODELS)
    assert table_scores(result.table) == table_scores(reference.table, TRIAL.stem)
    names = sorted(p.name for p in (out / "tasks").iterdir())
    assert names == sorted(f"{TRIAL.stem}.{m}.json" for m in MODELS)  # one each, no temporary leftovers


@pytest.mark.slow
def test_a_sweep_on_the_cluster_equals_a_local_run_bit_for_bit_and_resumes_only_what_is_missing(cluster, tmp_path):
    """Sweeps on the Dask engine (issue 32, point 3): chunks as tasks, written to the chunk store by the
    client as they land; bit for bit the local run on one device; a lost chunk is the only one recomputed."""
    v0 = np.linspace(0.2, 1.2, 24)
    local = wj.sweep(wj.Body(), wj.Shoe.hard(), v0=v0, chunk_size=8, progress=False)
    out = tmp_path / "store"
    remote = wj.sweep(wj.Body(), wj.Shoe.hard(), v0=v0, chunk_size=8, progress=False, out=out,
                      scheduler=cluster.scheduler_address)  # fmt: skip
    assert remote.chunks_computed == 3 and remote.chunks_loaded == 0
    for name in wj.METRIC_KEYS:
        np.testing.assert_array_equal(getattr(remote.metrics, name), getattr(local.metrics, name), err_msg=name)
    np.testing.assert_array_equal(remote.status, local.status)
    (out / "chunk_000001.npz").unlink()
    again = wj.sweep(wj.Body(), wj.Shoe.hard(), v0=v0, chunk_size=8, progress=False, out=out, resume=True,
                     scheduler=cluster.scheduler_address)  # fmt: skip
    assert again.chunks_computed == 1 and again.chunks_loaded == 2
    np.testing.assert_array_equal(again.metrics.impact_peak, local.metrics.impact_peak)
    with pytest.raises(ValueError, match="not both"):
        wj.sweep(wj.Body(), wj.Shoe.hard(), v0=v0, devices=wj_devices(), scheduler=cluster.scheduler_address)


def wj_devices():
    import jax

    return jax.devices()
