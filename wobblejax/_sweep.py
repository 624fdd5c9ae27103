"""Batches and grids of simulations: chunked, sharded over devices, on Dask workers, resumable.

One path: every member is integrated by the batch integrator (``_batch``: the model, step and
controller of :func:`wobblejax.simulate`, fused over a struct of arrays, the metrics' features found in
the loop and refined as :func:`wobblejax.metrics` refines them), under one ``jit`` per chunk shape,
the chunk's batch axis sharded over this process's devices, each device running its own loop; or
the chunks as tasks on Dask workers (``scheduler=``/``workers=``, ``_dask``). With a save grid
(``save_dt`` given) a member is ``simulate`` itself, vmapped, for comparisons with it. Results are
plain numpy arrays, in member order. The on-disk store behind ``out=``/``resume`` (``_store``) and
the progress bar (``_progress``) live apart.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import math

import jax
import jax.numpy as jnp
import numpy as np

from . import _dask
from ._atomic import atomic_path
from ._names import (
    DEFAULT_ATOL,
    DEFAULT_MAX_STEPS,
    DEFAULT_RTOL,
    DEFAULT_SAVE_DT,
    GRID_NAMES,
    IMPACT_WINDOW,
    MAX_RECORD_ROWS,
    METRIC_KEYS,
    RATIOS,
    RECORD_ROWS,
    STATUS,
    save_count,
)
from ._params import Body, Shoe, apply_grid
from ._plot import save_figure
from ._plot.sweep import plot_sweep
from ._program_hook import store_for
from ._progress import chunk_bar
from ._results import FLAG_NAMES, Metrics
from ._store import ChunkStore, fingerprint
from .models import DEFAULT, Model, get_model

#: rtol of the batch path at the solver's steps (``save_dt=None``; on a save grid, simulate's
#: ``DEFAULT_RTOL``): with every feature finished on the solution its metrics stay within 1e-5 here
#: (the evidence: benchmarks/RESULTS.md, "What was tried"; docs/metrics.md, "Accuracy").
BATCH_RTOL = 1e-6

#: Members per device in a chunk when ``chunk_size`` is not given (larger chunks amortize each
#: kernel's dispatch; the measurements: benchmarks/RESULTS.md, "Devices and chunk size"). Smaller
#: batches run in a smaller power-of-two chunk.
MEMBERS_PER_DEVICE = 1024

#: The batch path saves the state at the solver's own steps (``save_dt=None``): the metrics refine
#: between samples with exact derivatives of the GRF, so they need no interpolated grid, and dense
#: saving (``SaveAt(ts)``) was most of the cost of a vmapped solve on the CPU (see
#: benchmarks/RESULTS.md). A float ``save_dt`` instead saves at ``save_times(t1, save_dt)``: 0.1 ms
#: in the 50 ms impact window, ``save_dt`` after it; ``save_dt=1e-4`` is simulate's own grid.
BATCH_SAVE_DT = None
#: Step buffer of the batch path when ``max_steps`` is not given: 256 rows per 0.25 s simulated
#: (Table 1 takes 110-160 steps for 0.25 s). The metrics read every row, so a tight buffer is
#: faster than a loose one; a member that needs more steps is rerun with simulate's own
#: limit (``DEFAULT_MAX_STEPS``), so it fails (status 2) only where simulate would.
BATCH_STEPS_PER_SECOND = 1024
FINE_DT = DEFAULT_SAVE_DT
FINE_UNTIL = IMPACT_WINDOW


# --------------------------------------------------------------------------------------------
# The compiled chunk: simulate + metrics of every member, in one jit.


def save_times(t1: float, save_dt: float) -> np.ndarray:
    """Save times of the batch path's grid mode (s): FINE_DT apart until FINE_UNTIL, then save_dt apart."""
    save_count(t1, save_dt)  # validates
    if save_dt <= FINE_DT or t1 <= FINE_UNTIL + save_dt:
        return np.linspace(0.0, t1, save_count(t1, min(save_dt, FINE_DT)))
    fine = np.linspace(0.0, FINE_UNTIL, int(round(FINE_UNTIL / FINE_DT)) + 1)[:-1]
    coarse = np.linspace(FINE_UNTIL, t1, int(math.ceil((t1 - FINE_UNTIL) / save_dt - 1e-9)) + 1)
    return np.concatenate([fine, coarse])


@functools.cache
def _grid_chunk(model: Model = DEFAULT):
    """The compiled chunk of the grid mode (``save_dt`` given): ``simulate`` + metrics of every member,
    vmapped, one jit. Built on first use: it needs diffrax and equinox, which the batch integrator's
    path (every default batch and sweep) does not import."""
    import diffrax
    import equinox as eqx

    from ._metrics import run_metrics
    from ._simulate import fine_count, solve

    @eqx.filter_jit
    @eqx.debug.assert_max_traces(max_traces=None)  # counts its traces: eqx.debug.get_num_traces(chunk)
    def chunk(members, area, rtol, atol, *, t1: float, save_dt: float, max_steps: int):
        # Save at the solver's steps, or at save times that are a constant of the compiled program.
        ts = None if save_dt is None else save_times(t1, save_dt)

        def one(values):
            body, shoe = model.unchecked(values)  # bad values reach simulate's in-jit check: status 1, not an exception
            # The one solve path of simulate (throw=False), saving at the batch save times.
            # v0 < 0 (moving up at "touchdown") is invalid input, as in simulate: NaN makes it status 1.
            y0 = jnp.where(values["v0"] >= 0, model.touchdown_state(values["v0"]), jnp.nan)
            run = solve(
                body, shoe, y0, area, t1, rtol, atol, n_save=2 if ts is None else len(ts),
                max_steps=max_steps, adjoint=diffrax.RecursiveCheckpointAdjoint(), ts=ts,
                save_steps=ts is None, n_fine=0 if ts is None else fine_count(t1), model=model,
            )  # fmt: skip
            return run_metrics(run, polish=ts is None), run.status, run.num_steps

        return jax.vmap(one)(members)

    return chunk


def _mesh(devices=None):
    devices = np.array(jax.devices() if devices is None else list(devices))
    return jax.sharding.Mesh(devices, ("batch",))


def _compute_chunk(
    members: dict[str, np.ndarray], settings: BatchSettings, mesh, rows: int = RECORD_ROWS, model: Model = DEFAULT
) -> dict[str, np.ndarray]:
    """Run one padded chunk sharded over the mesh; return numpy arrays."""
    return _finish_chunk(_launch_chunk(members, settings, mesh, rows, model), members, settings, mesh, rows, model)


def _launch_chunk(members: dict[str, np.ndarray], settings: BatchSettings, mesh, rows: int = RECORD_ROWS,
                  model: Model = DEFAULT) -> dict:  # fmt: skip
    """Start one padded chunk sharded over the mesh; returns its outputs as jax arrays, which may
    still be computing (JAX dispatches asynchronously: ``_run_members`` starts the next chunk before
    it reads this one, so that no device waits for the host or for another device between chunks).

    At the solver's steps (``save_dt=None``) the chunk runs in the batch integrator (``_batch``),
    each device its own loop on its block of members; on a save grid, in ``simulate`` vmapped."""
    sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("batch"))
    global_in = {
        k: jax.make_array_from_callback(v.shape, sharding, lambda idx, v=v: v[idx]) for k, v in members.items()
    }
    scalars = [jnp.asarray(x, jnp.float64) for x in (settings.area, settings.rtol, settings.atol)]
    if settings.save_dt is None:
        tree = _batch_chunk(mesh, settings.t1, rows, global_in, *scalars, jnp.int32(settings.max_steps), model)
    else:
        m, status, steps = _grid_chunk(model)(global_in, *scalars, t1=settings.t1, save_dt=settings.save_dt,
                                  max_steps=settings.max_steps)  # fmt: skip
        tree = {**{name: getattr(m, name) for name in METRIC_KEYS}, **{n: getattr(m, n) for n in FLAG_NAMES}}
        tree.update(status=status, num_steps=steps, short=jnp.zeros_like(status, bool))
    return tree


def _batch_chunk(mesh, t1: float, rows: int, members: dict, area, rtol, atol, max_steps, model: Model):
    """``_batch.compiled(mesh, t1, rows, model)(members, area, rtol, atol, max_steps)``, through the
    installed program store where there is one (``_program_hook``); returns its jax arrays without
    waiting for them (the sweep starts the next chunk meanwhile)."""
    store = store_for(members, model)

    def build():  # only where the program is not stored yet: a warm sweep imports neither _batch nor diffrax
        from ._batch import compiled

        return compiled(mesh, t1, rows, model)

    if store is None:
        return build()(members, area, rtol, atol, max_steps)
    devices = [int(d.id) for d in mesh.devices.flat]
    key = {} if model == DEFAULT else {"model": repr(model)}  # the default's key as before
    return store("batch", build, (members, area, rtol, atol, max_steps), wait=False, t1=float(t1), rows=int(rows),
                 mesh=(mesh.axis_names, mesh.devices.shape, devices), **key)  # fmt: skip


def _finish_chunk(tree: dict, members: dict[str, np.ndarray], settings: BatchSettings, mesh, rows: int,
                  model: Model = DEFAULT) -> dict:  # fmt: skip
    """The numpy outputs of a launched chunk, with the members that outgrew the step limit or the
    record of the rise run again."""
    part = {k: np.array(v) for k, v in tree.items()}
    short = part.pop("short")
    # Members that outgrew the first step limit run again with simulate's, and members whose rise to
    # the impact peak outgrew the record with a longer one.
    again = np.flatnonzero(((part["status"] == 2) & bool(settings.retry_max_steps)) | short)
    if again.size and (settings.retry_max_steps or rows < MAX_RECORD_ROWS):
        ndev = mesh.devices.size
        size = int(math.ceil((1 << (again.size - 1).bit_length()) / ndev) * ndev)
        picked = np.concatenate([again, np.repeat(again[-1:], size - again.size)])
        larger = dataclasses.replace(settings, max_steps=settings.retry_max_steps or settings.max_steps, retry_max_steps=0)
        redo = _compute_chunk({k: v[picked] for k, v in members.items()}, larger, mesh,
                              rows=4 * rows if short.any() else rows, model=model)  # fmt: skip
        for k in part:
            part[k][again] = redo[k][: again.size]
    elif short.any():  # a rise longer than the longest record: reported as a step limit, never truncated
        part["status"][short] = 2
        for name in list(METRIC_KEYS) + list(FLAG_NAMES):
            part[name][short] = False if name in FLAG_NAMES else np.nan
    return part


# --------------------------------------------------------------------------------------------
# What a batch and a sweep return: per-member metrics, status and steps as numpy arrays, in member
# order; a sweep's shaped like its grid, with its CSV and its figure.


class BatchResult:
    """Metrics of a batch (``simulate_batch``), one entry per member, in member order.

    Attributes:
        metrics: a :class:`wobblejax.Metrics` of numpy arrays shaped ``(n,)``; NaN where a member
            failed or a feature does not exist.
        status: per-member code of ``wobblejax.STATUS`` (0 ok, 1 invalid input, 2 step limit ...).
        num_steps: accepted solver steps per member.
        chunks_computed, chunks_loaded: how many chunks this call computed, and read back from ``out``.
    """

    def __init__(self, columns: dict[str, np.ndarray], shape: tuple[int, ...], chunks_computed=0, chunks_loaded=0):
        self._columns = {k: v.reshape(shape) for k, v in columns.items()}
        fields = {n: self._columns[n] for n in list(METRIC_KEYS) + list(FLAG_NAMES)}
        self.metrics = Metrics(**fields)
        self.status = self._columns["status"]
        self.num_steps = self._columns["num_steps"]
        self.chunks_computed = chunks_computed
        self.chunks_loaded = chunks_loaded

    @property
    def shape(self) -> tuple[int, ...]:
        return self.status.shape

    @property
    def ok(self) -> np.ndarray:
        return self.status == 0

    def failures(self) -> dict[str, int]:
        """Number of failed members by reason."""
        codes, counts = np.unique(self.status[self.status != 0], return_counts=True)
        return {STATUS.get(int(c), str(int(c))): int(n) for c, n in zip(codes, counts, strict=True)}


class SweepResult(BatchResult):
    """A :class:`BatchResult` on a Cartesian grid (``sweep``): arrays shaped like the grid.

    Attributes:
        grid: the axes, ``{name: 1-D values}`` in keyword order (SI units, ``GRID_UNITS``).
        body, shoe, v0, t1, area: the base point the grid varies; ``model``: the model swept.
    """

    def __init__(self, columns, grid: dict[str, np.ndarray], base, model=None, **counts):
        super().__init__(columns, tuple(len(v) for v in grid.values()), **counts)
        self.grid = grid
        self.body, self.shoe, self.v0, self.t1, self.area = base
        self.model = model

    def points(self) -> dict[str, np.ndarray]:
        """The parameter values of every grid point, each shaped like the grid."""
        mesh = np.meshgrid(*self.grid.values(), indexing="ij")
        return dict(zip(self.grid, mesh, strict=True))

    def to_csv(self, path) -> None:
        """One row per grid point (C order): the parameter values, the metrics (SI names), flags, status.

        Parameter values are written to 15 significant digits, so a grid from ``np.linspace(0.2, 1, 5)``
        reads 0.6, as typed, not 0.6000000000000001; metrics in full (``repr``). Written atomically
        (a temporary file renamed into place): nothing half-written.
        """
        import csv

        points = {k: v.ravel() for k, v in self.points().items()}
        cols = {METRIC_KEYS[n]: getattr(self.metrics, n).ravel() for n in METRIC_KEYS}
        flags = {n: getattr(self.metrics, n).ravel() for n in FLAG_NAMES}
        header = list(points) + list(cols) + list(flags) + ["status"]
        with atomic_path(path, fsync=True) as tmp, open(tmp, "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(header)
            for i in range(self.status.size):
                row = [repr(float(f"{float(points[k][i]):.15g}")) for k in points]
                row += ["" if np.isnan(cols[k][i]) else repr(float(cols[k][i])) for k in cols]
                row += [int(bool(flags[k][i])) for k in flags] + [int(self.status.ravel()[i])]
                writer.writerow(row)

    def plot(self, path=None, *, kind: str = "metrics", metrics=("impact_peak", "active_peak"), max_curves=7):
        """A figure of the sweep, saved to ``path`` (PNG) if given; returns the figure.

        ``kind="metrics"``: each metric (N, s or N/s) against the first grid axis, one line per value
        of the second axis (others at their first value). ``kind="grf"``: a family of GRF curves
        like Fig. 3, re-simulated for up to ``max_curves`` values along the first axis.
        """

        fig = plot_sweep(self, kind=kind, metrics=metrics, max_curves=max_curves)
        if path is not None:
            save_figure(fig, path, fsync=True, close=False)
        return fig


# --------------------------------------------------------------------------------------------
# Members: flat numpy arrays of every Body and Shoe field plus v0.


def _leaf(value, n: int, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        return np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{name} must be a scalar or have shape ({n},), got {arr.shape}")
    return arr


def _batch_size(*trees) -> int:
    sizes = {int(np.shape(x)[0]) for t in trees for x in jax.tree_util.tree_leaves(t) if np.ndim(x) > 0}
    if len(sizes) > 1:
        raise ValueError(f"batch leaves must share one leading size, got sizes {sorted(sizes)}")
    return sizes.pop() if sizes else 1


# --------------------------------------------------------------------------------------------
# The driver.


def _run_members(members, settings, *, chunk_size, progress, out, resume, devices=None, desc="sweep",
                 model: Model = DEFAULT, scheduler: str | None = None, workers: int | None = None):  # fmt: skip
    n = len(members["v0"])
    on_dask = scheduler is not None or workers is not None
    if jax.process_count() > 1:
        raise ValueError("a sweep runs in one process (its devices) or on a Dask cluster (scheduler= or workers=), "
                         "not under jax.distributed")  # fmt: skip
    if on_dask and devices is not None:
        raise ValueError("give devices (this process) or a Dask cluster (scheduler or workers), not both")
    mesh = None if on_dask else _mesh(devices)
    ndev = 1 if on_dask else mesh.devices.size  # a Dask task runs its chunk on one device of its worker
    if chunk_size is None:
        chunk_size = MEMBERS_PER_DEVICE * ndev
    if not isinstance(chunk_size, int | np.integer) or chunk_size <= 0:
        raise ValueError(f"chunk_size must be a positive integer, got {chunk_size!r}")
    # Whole devices per chunk; a batch smaller than a chunk runs in the next power of two (padded),
    # so small sweeps stay cheap while sizes share a few compiled shapes.
    small = 1 << max(n - 1, 0).bit_length()
    chunk_size = int(math.ceil(min(int(chunk_size), small) / ndev) * ndev)
    n_chunks = max(1, math.ceil(n / chunk_size))
    store = None
    if out is not None:
        described = dataclasses.asdict(settings) | ({} if model == DEFAULT else {"model": repr(model)})
        key = fingerprint(members, described, chunk_size, ndev)
        store = ChunkStore(out, key, n, chunk_size, resume, devices=ndev)
    elif resume:
        raise ValueError("resume=True needs out=, the directory to resume from (CLI: --resume needs --out)")
    columns: dict[str, list] = {}
    computed = loaded = 0
    bounds = [(k * chunk_size, min(n, (k + 1) * chunk_size)) for k in range(n_chunks)]
    try:
        stored = {}
        if store is not None and resume:
            stored = {k: part for k in range(n_chunks) if (part := store.load(k, *bounds[k])) is not None}
    except BaseException:
        if store is not None:
            store.close()
        raise
    if on_dask:
        try:
            parts = _dask_chunks(members, settings, bounds, stored, chunk_size, store, model, scheduler=scheduler,
                                 workers=workers, progress=progress, desc=desc)  # fmt: skip
        finally:
            if store is not None:
                store.close()
        merged = {key: np.concatenate([parts[k][key] for k in range(n_chunks)]) for key in parts[0]}
        return merged, dict(chunks_computed=n_chunks - len(stored), chunks_loaded=len(stored))
    bar = chunk_bar(n_chunks, progress, desc)
    parts: dict[int, dict] = {}
    running: list[tuple] = []  # the chunk launched and not yet read: (k, its members, its outputs)

    def finish():
        nonlocal computed
        k, chunk, launched = running.pop(0)
        start, stop = bounds[k]
        outputs = _finish_chunk(launched, chunk, settings, mesh, RECORD_ROWS, model)
        parts[k] = {key: v[: stop - start] for key, v in outputs.items()}
        if store is not None:
            store.save(k, start, stop, parts[k])
        computed += 1
        if bar is not None:
            bar.update(1)

    try:
        for k, (start, stop) in enumerate(bounds):
            part = stored.pop(k, None)
            if part is None:
                # Pad the last chunk with copies of its last member: every chunk has one shape,
                # so one compile serves the whole sweep (and the next sweep of any size).
                chunk = _padded(members, start, stop, chunk_size)
                running.append((k, chunk, _launch_chunk(chunk, settings, mesh, model=model)))
                if len(running) > 1:  # read the previous chunk while this one computes
                    finish()
            else:
                parts[k] = part
                loaded += 1
                if bar is not None:
                    bar.update(1)
        while running:
            finish()
        for k in range(n_chunks):
            for key, v in parts.pop(k).items():
                columns.setdefault(key, []).append(v)
    finally:
        if bar is not None:
            bar.close()
        if store is not None:
            store.close()
    merged = {key: np.concatenate(v) for key, v in columns.items()}
    return merged, dict(chunks_computed=computed, chunks_loaded=loaded)


def _padded(members: dict[str, np.ndarray], start: int, stop: int, chunk_size: int) -> dict[str, np.ndarray]:
    """Members start..stop, the last chunk padded with copies of its last member to ``chunk_size``."""
    pad = chunk_size - (stop - start)
    return {key: np.concatenate([v[start:stop], np.repeat(v[stop - 1 : stop], pad)]) for key, v in members.items()}


def _dask_chunks(members, settings, bounds, stored, chunk_size, store, model, *, scheduler, workers, progress,
                 desc) -> dict[int, dict]:  # fmt: skip
    """The chunks not in ``stored`` as Dask tasks (:func:`run_chunk_task`), each written to ``store`` as it
    lands; a chunk that fails raises after the others have landed (``resume`` then computes only it)."""
    specs = {}
    for k, (start, stop) in enumerate(bounds):
        if k in stored:
            continue
        chunk = _padded(members, start, stop, chunk_size)
        digest = hashlib.sha256(b"".join(chunk[key].tobytes() for key in sorted(chunk)))
        digest.update(repr((dataclasses.asdict(settings), model)).encode())
        specs[str(k)] = {"members": chunk, "settings": dataclasses.asdict(settings), "rows": RECORD_ROWS,
                         "model": model.name if get_model(model.name) == model else model,
                         "fingerprint": digest.hexdigest()[:20]}  # fmt: skip
    parts = {k: part for k, part in stored.items()}
    failed = []
    if specs:
        show = bool(progress) if progress is not None else len(specs) >= 4
        with _dask.client(workers=workers, scheduler=scheduler) as client:
            for name, result in _dask.map_tasks(client, run_chunk_task, specs, progress=show, label=desc):
                k = int(name)
                if "outputs" not in result:
                    failed.append(f"chunk {k + 1}: {result.get('error', 'failed')}")
                    continue
                start, stop = bounds[k]
                parts[k] = {key: v[: stop - start] for key, v in result["outputs"].items()}
                if store is not None:
                    store.save(k, start, stop, parts[k])
    if failed:
        kept = " (the others are stored: resume=True computes only these)" if store is not None else ""
        raise RuntimeError(f"{len(failed)} of {len(specs)} chunks failed{kept}: {failed[0]}")
    return parts


def run_chunk_task(spec: dict) -> dict:
    """One chunk of a batch as a Dask task (plain data in: the chunk's member columns, the settings as a
    dict, the model's registered name; numpy out): run in the worker on one of its devices, exactly as a
    local run of one device computes it."""
    _dask.configure_worker()
    settings = BatchSettings(**spec["settings"])
    mesh = _mesh(jax.devices()[:1])
    return {"outputs": _compute_chunk(spec["members"], settings, mesh, spec["rows"], get_model(spec["model"]))}


@dataclasses.dataclass(frozen=True)
class BatchSettings:
    """What every member of a batch shares: t1 (s), the area factor, save_dt (s; None: the solver's
    steps), rtol, atol, the step limit, and the limit a member that reaches it is rerun at (0: none,
    the user's own limit is final). ``checked`` builds it from the API's arguments and validates them."""

    t1: float
    area: float
    save_dt: float | None
    rtol: float
    atol: float
    max_steps: int
    retry_max_steps: int

    @classmethod
    def checked(cls, t1, area, save_dt, rtol, atol, max_steps) -> BatchSettings:
        save_count(t1, t1 if save_dt is None else save_dt)  # validates t1 and save_dt with simulate's messages
        retry_max_steps = 0  # a max_steps given by the user is the limit
        if max_steps is None:
            max_steps = max(256, math.ceil(BATCH_STEPS_PER_SECOND * float(t1)))
            retry_max_steps = max(DEFAULT_MAX_STEPS, 16 * max_steps)
        if rtol is None:
            rtol = BATCH_RTOL if save_dt is None else DEFAULT_RTOL
        for name, value in (("area", area), ("rtol", rtol), ("atol", atol)):
            v = float(value)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        if not isinstance(max_steps, int) or max_steps <= 0:
            raise ValueError(f"max_steps must be a positive integer, got {max_steps!r}")
        return cls(t1=float(t1), area=float(area), save_dt=None if save_dt is None else float(save_dt),
                   rtol=float(rtol), atol=float(atol), max_steps=int(max_steps),
                   retry_max_steps=retry_max_steps)  # fmt: skip


def simulate_batch(
    bodies: Body,
    shoes: Shoe,
    v0s=0.6,
    *,
    t1: float = 0.25,
    area=None,
    save_dt: float | None = BATCH_SAVE_DT,
    rtol=None,
    atol=DEFAULT_ATOL,
    max_steps: int | None = None,
    chunk_size: int | None = None,
    progress: bool | None = None,
    out=None,
    resume: bool = False,
    devices=None,
    model: Model | str | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
) -> BatchResult:
    """Metrics of an arbitrary batch: Body/Shoe pytrees whose leaves are scalars or shape (n,), v0s (m/s).

    Every member is ``metrics(simulate(body_i, shoe_i, v0=v0_i, ..., throw=False))`` (at the solver's
    steps, with each feature also polished on the solution); a member that fails (invalid value,
    step limit) gets its ``status`` code and NaN metrics, the others go on.

    Args:
        bodies, shoes, v0s: the members (``bodies``: the model's body records); scalars broadcast.
            Bodies/Shoes with out-of-range values
            can be built with ``jax.tree_util.tree_map`` from valid ones (they become status 1).
        t1, area, atol: as in :func:`wobblejax.simulate` (area: the model's ``default_area`` by default).
        rtol: default ``BATCH_RTOL`` (1e-6) at the solver's steps, simulate's 1e-7 on a save grid.
        max_steps: solver step limit, also the length of the step buffer; default 256 per 0.25 s,
            with members that need more rerun at simulate's limit (20,000 steps).
        save_dt: None (default) samples the trajectory at the solver's own steps, which is all the
            metrics need (see ``BATCH_SAVE_DT``); a float saves on ``save_times(t1, save_dt)``
            instead, and 1e-4 gives simulate's own uniform grid, bit for bit.
        chunk_size: members per compiled call (rounded to whole devices); default
            ``MEMBERS_PER_DEVICE`` per device. All chunks share one shape: one compile.
        progress: a progress bar over chunks (tqdm if installed, else a line on stderr); None shows
            it for 4 chunks or more.
        out: a directory; each finished chunk is written there atomically, so a killed run loses
            at most the chunk in flight. ``resume=True`` reads the finished chunks back and computes
            only the rest (the directory's manifest must fingerprint the same batch).
        model: the model of every member (``wobblejax.models``); default Liu & Nigg (2000).
        scheduler, workers: run the chunks as tasks on Dask (the ``study`` extra): on the running
            scheduler at ``scheduler`` (``tcp://host:8786``), or on a LocalCluster of ``workers``
            processes on this machine. Each task computes its chunk on one device of its worker, bit for
            bit as a local run on one device; ``out``/``resume`` work as locally (the client writes each
            chunk as it lands). A model runs on the workers by its registered name.

    The batch axis is sharded over ``devices`` (default ``jax.devices()``, this process's). Beyond one
    machine a sweep runs on Dask (``scheduler=``), not under ``jax.distributed`` (a ValueError): the
    chunks are independent tasks, and the Dask path measured as fast on one machine (benchmarks/RESULTS.md).
    """
    model = DEFAULT if model is None else get_model(model)
    v0s = np.asarray(v0s, dtype=np.float64)  # a list of velocities is one leaf, not many scalars
    n = _batch_size(bodies, shoes, v0s)
    members = {name: _leaf(getattr(bodies, name), n, name) for name in model.body_fields}
    members.update({name: _leaf(getattr(shoes, name), n, name) for name in Shoe.FIELDS})
    members["v0"] = _leaf(v0s, n, "v0s")
    area = model.default_area if area is None else area
    settings = BatchSettings.checked(t1, area, save_dt, rtol, atol, max_steps)
    columns, counts = _run_members(members, settings, chunk_size=chunk_size, progress=progress, out=out,
                                   resume=resume, devices=devices, desc="batch", model=model, scheduler=scheduler,
                                   workers=workers)  # fmt: skip
    return BatchResult(columns, (n,), **counts)


def sweep(
    body: Body | None = None,
    shoe: Shoe | None = None,
    *,
    v0=0.6,
    t1: float = 0.25,
    area=None,
    save_dt: float | None = BATCH_SAVE_DT,
    rtol=None,
    atol=DEFAULT_ATOL,
    max_steps: int | None = None,
    chunk_size: int | None = None,
    progress: bool | None = None,
    out=None,
    resume: bool = False,
    devices=None,
    scheduler: str | None = None,
    workers: int | None = None,
    model: Model | str | None = None,
    **grids,
) -> SweepResult:
    """Metrics over the Cartesian grid of the keyword axes, in keyword order (sections 2-3).

    Each grid keyword names a Body field (m1..c4), a Shoe field (a..e), ``v0`` (m/s) or a mass
    ratio, ``r_lm = m1/m2`` at constant m1 + m2 or ``r_um = m3/m4`` at constant m3 + m4, with a 1-D
    array of values. Other fields come from ``body`` (Table 1), ``shoe`` (hard shoe) and ``v0``.
    Example: ``sweep(Body(), Shoe.hard(), v0=..., k1=np.linspace(4e3, 8e3, 5), r_lm=[0.5, 1, 2])``;
    here ``v0`` is a scalar, and becomes an axis if given an array.

    Returns a :class:`SweepResult`: ``.metrics`` fields shaped like the grid, ``.grid``, ``.status``,
    ``.to_csv(path)``, ``.plot(...)``. Chunking, progress, sharding, ``out``/``resume`` and the Dask
    engine (``scheduler``/``workers``) are as in :func:`simulate_batch`. ``model``: the model of every
    grid point (``wobblejax.models``; default Liu & Nigg 2000): its body fields and exposed contact-law
    fields are the grid's names (the mass ratios where it has m1, m2 or m3, m4), its default body, shoe
    and area the base.
    """
    if np.ndim(v0) > 0:
        grids = {"v0": v0, **grids}
        v0 = 0.6
    return sweep_axes(body, shoe, grids, v0=v0, t1=t1, area=area, save_dt=save_dt, rtol=rtol, atol=atol,
                      max_steps=max_steps, chunk_size=chunk_size, progress=progress, out=out,
                      resume=resume, devices=devices, scheduler=scheduler, workers=workers, model=model)  # fmt: skip


def grid_names(model: Model = DEFAULT) -> tuple[str, ...]:
    """The names a sweep of ``model`` can vary: its body fields, its exposed contact-law fields, ``v0`` and
    the mass ratios whose two masses it has (``r_lm = m1/m2``, ``r_um = m3/m4``)."""
    if model == DEFAULT:
        return GRID_NAMES
    ratios = tuple(r for r, pair in RATIOS.items() if all(m in model.body_fields for m in pair))
    return tuple(model.body_fields) + tuple(model.shoe_fields) + ("v0",) + ratios


def sweep_axes(body, shoe, grids: dict, *, v0=0.6, t1=0.25, area=None, save_dt=BATCH_SAVE_DT, rtol=None,
               atol=DEFAULT_ATOL, max_steps=None, chunk_size=None, progress=None, out=None,
               resume=False, devices=None, scheduler=None, workers=None, model=None) -> SweepResult:  # fmt: skip
    """:func:`sweep` with the axes as one ordered dict (``v0`` may be one of them); for the CLI."""
    model = DEFAULT if model is None else get_model(model)
    body = model.default_body() if body is None else body
    shoe = model.default_shoe() if shoe is None else shoe
    area = model.default_area if area is None else area
    if not grids:
        raise ValueError("sweep needs at least one grid axis, e.g. v0=np.linspace(0.2, 1.2, 11)")
    known = grid_names(model)
    unknown = [g for g in grids if g not in known]
    if unknown:
        raise ValueError(f"unknown sweep parameter {unknown[0]!r} (known: {', '.join(known)})")
    for ratio, pair in RATIOS.items():
        clash = [m for m in pair if m in grids]
        if ratio in grids and clash:
            raise ValueError(f"{ratio} sets {pair[0]} and {pair[1]}: do not sweep {clash[0]} with it")
    axes = {}
    for name, values in grids.items():
        arr = np.asarray(values, dtype=np.float64)
        if arr.ndim == 0:
            arr = arr.reshape(1)
        if arr.ndim != 1 or arr.size == 0:
            raise ValueError(f"sweep {name} needs a non-empty 1-D array of values, got shape {arr.shape}")
        axes[name] = arr
    shape = tuple(len(a) for a in axes.values())
    n = int(np.prod(shape))
    mesh = np.meshgrid(*axes.values(), indexing="ij")
    values = {k: np.full(n, x) for k, x in model.columns(body, shoe, v0=v0).items()}
    apply_grid(values, {name: m.ravel() for name, m in zip(axes, mesh, strict=True)})
    members = {k: np.asarray(v, dtype=np.float64) for k, v in values.items()}
    settings = BatchSettings.checked(t1, area, save_dt, rtol, atol, max_steps)
    columns, counts = _run_members(members, settings, chunk_size=chunk_size, progress=progress, out=out,
                                   resume=resume, devices=devices, scheduler=scheduler, workers=workers,
                                   model=model)  # fmt: skip
    return SweepResult(columns, axes, (body, shoe, float(v0), float(t1), float(area)), model=model, **counts)
