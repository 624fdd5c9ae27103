"""The on-disk sweep store: one sweep per folder, chunks that say whose they are, nothing left behind."""

import fcntl
import json
import os
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import wobblejax as wj

V_A = np.linspace(0.2, 1.2, 8)
V_B = np.linspace(0.3, 1.3, 8)
CHUNK = 4


def _sweep(v0, out, **kw):
    return wj.sweep(wj.Body(), wj.Shoe.hard(), v0=v0, chunk_size=CHUNK, out=out, progress=False, **kw)


def test_foreign_chunks_are_recomputed_not_returned(tmp_path):
    """Chunks of sweep A under sweep B's manifest (what a race used to leave) must not come back as B's."""
    a, b = tmp_path / "a", tmp_path / "b"
    res_a = _sweep(V_A, a)
    res_b = _sweep(V_B, b)
    for chunk in sorted(a.glob("chunk_*.npz")):  # B's folder now holds A's chunks
        (b / chunk.name).write_bytes(chunk.read_bytes())
    with pytest.warns(RuntimeWarning, match="belongs to another sweep; computing this chunk again"):
        again = _sweep(V_B, b, resume=True)
    assert again.chunks_loaded == 0 and again.chunks_computed == 2
    np.testing.assert_array_equal(again.metrics.impact_peak, res_b.metrics.impact_peak)
    assert not np.allclose(res_a.metrics.impact_peak, res_b.metrics.impact_peak)


def test_a_folder_in_use_is_refused(tmp_path):
    """While one sweep holds the folder, a second (new or resumed) is refused before any work."""
    out = tmp_path / "s"
    _sweep(V_A, out)
    fd = os.open(out / ".lock", os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # another process's running sweep
        with pytest.raises(ValueError, match="in use by another running sweep"):
            _sweep(V_A, out, resume=True)
    finally:
        os.close(fd)
    assert _sweep(V_A, out, resume=True).chunks_loaded == 2  # released: resumable again


def test_stale_temporary_chunks_are_removed_and_damage_is_reported(tmp_path):
    out = tmp_path / "s"
    fresh = _sweep(V_A, out)
    stale = out / ".chunk_000001.npz.za984j4p.npz"  # what a SIGKILL during a chunk write leaves
    stale.write_bytes(b"PK\x03\x04 half a chunk")
    damaged = out / "chunk_000001.npz"
    damaged.write_bytes(damaged.read_bytes()[:100])
    with pytest.warns(RuntimeWarning, match=r"chunk_000001\.npz: unreadable .*computing this chunk again"):
        again = _sweep(V_A, out, resume=True)
    assert not stale.exists()
    assert again.chunks_loaded == 1 and again.chunks_computed == 1
    np.testing.assert_array_equal(again.metrics.impact_peak, fresh.metrics.impact_peak)


_RACER = textwrap.dedent(
    """
    import json, sys, time
    from pathlib import Path
    import jax
    jax.config.update("jax_enable_x64", True)
    import numpy as np
    import wobblejax as wj
    from wobblejax._programs import enable_compilation_cache
    enable_compilation_cache()
    name, root, rounds = sys.argv[1], Path(sys.argv[2]), int(sys.argv[3])
    v0 = np.linspace(0.2, 1.2, 8) if name == "a" else np.linspace(0.3, 1.3, 8)
    wj.sweep(wj.Body(), wj.Shoe.hard(), v0=v0, chunk_size=4, progress=False)  # compile before the race
    for r in range(rounds):
        (root / f"ready_{name}_{r}").touch()
        while not (root / f"go_{r}").exists():
            pass  # spin: both start within microseconds of the release
        try:
            wj.sweep(wj.Body(), wj.Shoe.hard(), v0=v0, chunk_size=4, progress=False, out=root / f"race_{r}")
            outcome = "ok"
        except ValueError as err:
            outcome = "refused: " + str(err)
        (root / f"result_{name}_{r}").write_text(outcome)
    """
)


@pytest.mark.slow
def test_two_sweeps_released_together_on_one_folder(tmp_path):
    """Two processes start sweeps of different values on one --out at the same instant, several
    rounds: one wins, the other is refused in one line, and resuming gives the winner's numbers
    (the loser's values are refused), never a mixture."""
    rounds = 6
    env = dict(os.environ, JAX_ENABLE_X64="1", JAX_PLATFORMS="cpu")
    kids = {n: subprocess.Popen([sys.executable, "-c", _RACER, n, str(tmp_path), str(rounds)], env=env,
                                stderr=subprocess.PIPE) for n in "ab"}  # fmt: skip
    fresh = {"a": wj.sweep(wj.Body(), wj.Shoe.hard(), v0=V_A, chunk_size=CHUNK),
             "b": wj.sweep(wj.Body(), wj.Shoe.hard(), v0=V_B, chunk_size=CHUNK)}  # fmt: skip
    try:
        for r in range(rounds):
            deadline = time.monotonic() + 300
            while not all((tmp_path / f"ready_{n}_{r}").exists() for n in "ab"):
                assert time.monotonic() < deadline and all(k.poll() is None for k in kids.values()), "racer died"
                time.sleep(0.01)
            (tmp_path / f"go_{r}").touch()
        for kid in kids.values():
            _, err = kid.communicate(timeout=300)
            assert kid.returncode == 0, err.decode()[-2000:]
    finally:
        for kid in kids.values():
            if kid.poll() is None:
                kid.kill()
    for r in range(rounds):
        out = tmp_path / f"race_{r}"
        outcome = {n: (tmp_path / f"result_{n}_{r}").read_text() for n in "ab"}
        winners = [n for n in "ab" if outcome[n] == "ok"]
        assert len(winners) == 1, (r, outcome)
        loser = "b" if winners[0] == "a" else "a"
        assert outcome[loser].startswith("refused: ") and "\n" not in outcome[loser], outcome[loser]
        assert json.loads((out / "manifest.json").read_text())["members"] == 8
        with pytest.raises(ValueError, match="holds a different sweep"):
            _sweep(V_A if loser == "a" else V_B, out, resume=True)
        res = _sweep(V_A if winners[0] == "a" else V_B, out, resume=True)
        assert res.chunks_loaded == 2 and res.chunks_computed == 0
        np.testing.assert_array_equal(res.metrics.impact_peak, fresh[winners[0]].metrics.impact_peak)
        np.testing.assert_array_equal(res.metrics.max_loading_rate, fresh[winners[0]].metrics.max_loading_rate)


def test_a_resume_on_another_device_count_is_refused_with_the_reason(tmp_path):
    """Issue 33 item 6: each device runs its own loop on its block of a chunk, so a chunk computed on 2
    devices can differ in its last bits from one on 4; the fingerprint holds the device count and a
    resume on another count says why it cannot go on bit for bit."""
    from wobblejax._store import ChunkStore, fingerprint

    members, settings = {"v0": V_A}, {"t1": 0.25}
    assert fingerprint(members, settings, CHUNK, 2) != fingerprint(members, settings, CHUNK, 4)
    out = tmp_path / "s"
    ChunkStore(out, fingerprint(members, settings, CHUNK, 2), 8, CHUNK, False, devices=2).close()
    with pytest.raises(ValueError, match="was computed on 2 devices and this run has 4: .* cannot resume bit for bit"):
        ChunkStore(out, fingerprint(members, settings, CHUNK, 4), 8, CHUNK, True, devices=4)
    ChunkStore(out, fingerprint(members, settings, CHUNK, 2), 8, CHUNK, True, devices=2).close()  # the same layout


@pytest.mark.parametrize("edit", ["a text column", "a column of the wrong length", "an edited value"])
def test_a_hand_edited_chunk_is_named_and_computed_again(tmp_path, edit):
    """Issue 33 item 9: a chunk whose contents were changed under its intact fingerprint (a text column,
    a column one member too long, one value changed) fails its checksum: named in a warning and
    computed again, as a damaged chunk is; the sweep's results equal a clean run's."""
    out = tmp_path / "s"
    fresh = _sweep(V_A, out)
    path = out / "chunk_000001.npz"
    with np.load(path) as data:
        columns = {name: data[name] for name in data.files}
    if edit == "a text column":
        columns["impact_peak"] = np.array(["n/a"] * CHUNK)
    elif edit == "a column of the wrong length":
        columns["impact_peak"] = np.append(columns["impact_peak"], 1.0)
    else:
        columns["impact_peak"] = columns["impact_peak"] * (1 + 1e-9)
    with open(path, "wb") as fh:
        np.savez(fh, **columns)
    with pytest.warns(RuntimeWarning, match=r"chunk_000001\.npz: its contents do not match its checksum"):
        again = _sweep(V_A, out, resume=True)
    assert again.chunks_loaded == 1 and again.chunks_computed == 1
    np.testing.assert_array_equal(again.metrics.impact_peak, fresh.metrics.impact_peak)
    again.to_csv(tmp_path / "s.csv")  # the text column once raised TypeError here
