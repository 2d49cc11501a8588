"""One batch run by several processes (on one host or many): starting ``jax.distributed`` for it.

Every process calls the same batch function with the same arguments. The batch
driver then shards each chunk over every process's devices (``jax.devices()``),
each process feeds and computes its own shards, and the results are gathered
to all of them (:mod:`rippljax.batch`). On CPU the processes exchange data by
gloo over TCP (``jax_cpu_collectives_implementation = "gloo"``, JAX's default,
set here so that a changed default cannot leave the processes without
collectives). JAX must not have computed anything before :func:`start`.
"""

from __future__ import annotations

import contextlib
import os
import sys

import jax

from . import arguments as arg

#: Seconds a process waits for the others to connect (and, at exit, to finish) before it fails.
DEFAULT_TIMEOUT_S = 300


def check_arguments(coordinator_address, num_processes, process_id, timeout_s=DEFAULT_TIMEOUT_S) -> None:
    """Raise ValueError naming the argument unless they describe one process of a valid group.

    ``coordinator_address`` is ``host:port`` of process 0 (the port free there and
    the same for all), ``num_processes`` ≥ 1, ``0 <= process_id < num_processes``.
    """
    host, _, port = str(coordinator_address).rpartition(":")
    if not host or not port.isdigit() or not 1 <= int(port) <= 65535:
        raise ValueError(f"coordinator_address: expected host:port with a port 1 to 65535 (process 0's address), "
                         f"got {coordinator_address!r}")
    if isinstance(num_processes, bool) or not isinstance(num_processes, int) or num_processes < 1:
        raise ValueError(f"num_processes: must be an integer >= 1, got {num_processes!r}")
    if isinstance(process_id, bool) or not isinstance(process_id, int) or not 0 <= process_id < num_processes:
        raise ValueError(f"process_id: must be an integer from 0 to num_processes - 1 = {num_processes - 1}, "
                         f"got {process_id!r}")
    if isinstance(timeout_s, bool) or not isinstance(timeout_s, int) or timeout_s < 1:
        raise ValueError(f"timeout_s: must be an integer number of seconds >= 1, got {timeout_s!r}")


@arg.accepts("rippljax.distributed.start", coordinator_address=arg.Text(), num_processes=arg.Whole(1),
             process_id=arg.Whole(0), timeout_s=arg.Whole(1))
def start(coordinator_address: str, num_processes: int, process_id: int, *,
          timeout_s: int = DEFAULT_TIMEOUT_S) -> None:
    """Join this process to a group of ``num_processes`` that run one batch together.

    Process 0 serves as coordinator at ``coordinator_address`` (``host:port``).
    Connecting, the heartbeat and the wait for the others at exit are each bounded
    by ``timeout_s``: a missing process makes the others fail instead of waiting
    for ever. Raises ValueError naming a bad argument, and when JAX has already
    started its backend in this process (``jax.distributed`` must come first).
    """
    check_arguments(coordinator_address, num_processes, process_id, timeout_s)
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    try:
        jax.distributed.initialize(coordinator_address, num_processes, process_id, initialization_timeout=timeout_s,
                                   heartbeat_timeout_seconds=timeout_s, shutdown_timeout_seconds=timeout_s)
    except RuntimeError as error:  # no coordinator in time, started twice or after the backend: JAX says which
        raise ValueError(f"coordinator_address: jax.distributed did not start: {error}") from None


@contextlib.contextmanager
def native_stdout_to_stderr():
    """Send what native code writes to stdout (file descriptor 1) to stderr meanwhile.

    Gloo reports each connection between processes on stdout ("[Gloo] Rank 0 is
    connected to 1 peer ranks..."), which would corrupt a command's JSON there.
    Python's writes to ``sys.stdout`` meanwhile go to stderr as well.
    """
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        os.dup2(2, 1)
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)
