"""Coordination of the processes of one ``jax.distributed`` run (a sweep over several hosts)."""

from __future__ import annotations

import itertools

#: How long a process waits for the others at a barrier (ms): one may still be compiling.
BARRIER_TIMEOUT_MS = 3_600_000
_BARRIERS = itertools.count()


def barrier(name: str) -> None:
    """Wait for every process (jax.distributed's coordination service, no device collective) before a
    collective: gloo sets a collective up with a 30 s deadline, shorter than one process may spend
    compiling while another waits (the loopback test failed so under load). Every process passes the
    same barriers in the same order, so the counter names them alike."""
    from jax._src import distributed  # the coordination client: jax has no public barrier without a collective

    client = distributed.global_state.client
    if client is not None:
        client.wait_at_barrier(f"wobblejax-{name}-{next(_BARRIERS)}", timeout_in_ms=BARRIER_TIMEOUT_MS)
