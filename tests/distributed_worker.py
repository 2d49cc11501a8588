"""One process of tests/test_distributed.py: a sweep and a master-curve tabulation, saved to an .npz.

``python distributed_worker.py OUT.npz join HOST:PORT N ID`` runs them as
process ID of N under ``jax.distributed`` (rippljax.distributed.start), as a
user's script on each host would. ``... OUT.npz reference ARGS...`` runs them in
this one process on its devices, then ``rippljax sweep ARGS`` (rippljax.cli.main)
and saves its exit code and stdout too: the single-process reference of both.
"""

import contextlib
import io
import sys

import numpy as np

#: The scenes of the comparison: short lines, two chunks of 4 with padding, so that every
#: path (sharding, padding, several chunks, gathering) runs, at small cost.
SWEEP_K_N_M = np.linspace(0.8, 3.0, 6)
SWEEP_LENGTH_UM = 2.5
SWEEP_CHUNK = 4
MASTER_GAMMAS = np.array([0.3, 0.6, 0.9, 1.2, 1.5])
MASTER_LENGTH_OVER_SIGMA = 40.0


def _recording_chunk_devices():
    """Record, for every chunk the batch driver runs, its devices in all and those of this process."""
    from rippljax import batch

    seen, run = [], batch._ChunkRunner.fn

    def fn(self, x):
        seen.append((len(x.sharding.device_set), len(x.addressable_shards)))
        return run(self, x)

    batch._ChunkRunner.fn = fn
    return seen


def _results():
    import jax

    import rippljax as rj
    from rippljax.master.tabulate import tabulate

    chunks = _recording_chunk_devices()

    scene = rj.figure_3("a").replace(length_um=SWEEP_LENGTH_UM)
    result = rj.sweep(scene, {"k_N_m": SWEEP_K_N_M}, chunk_size=SWEEP_CHUNK)
    out = {f"sweep_{name}": np.asarray(value) for name, value in result.observables._asdict().items()
           if value is not None}
    out |= {f"master_{name}": np.asarray(value)
            for name, value in tabulate(MASTER_GAMMAS, length_over_sigma=MASTER_LENGTH_OVER_SIGMA).items()}
    out |= {"chunk_devices": np.array(chunks), "process_count": jax.process_count(), "device_count": jax.device_count(),
            "local_device_count": jax.local_device_count()}
    return out


def _command_line(argv):
    from rippljax.cli.main import main as cli_main

    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        code = cli_main(["sweep", *argv])
    return {"cli_code": code, "cli_stdout": stdout.getvalue()}


def main(argv):
    path, mode, rest = argv[0], argv[1], argv[2:]
    if mode == "join":
        from rippljax import distributed

        coordinator, processes, process_id = rest
        distributed.start(coordinator, int(processes), int(process_id), timeout_s=60)
        np.savez(path, **_results())
    else:
        np.savez(path, **_results(), **_command_line(rest))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
