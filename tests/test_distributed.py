"""Sweeps past one process: two processes under jax.distributed give one process's results bit for bit.

Launched as a user would on one machine: the coordinator on 127.0.0.1 at a free
port, one device per process (two in all), against one process with two
devices, so that each device computes the same shard of the same program.
Every wait is bounded (the processes' own timeout, and the test's), so a hang
fails instead of blocking.
"""

import json
import os
import pathlib
import socket
import subprocess
import sys

import numpy as np
import pytest

from rippljax.cli.main import main

HERE = pathlib.Path(__file__).parent
WORKER = HERE / "distributed_worker.py"
#: Seconds the processes may take together (each waits at most 60 s for its peer).
WAIT_S = 420
#: A sweep as a user would share it: 6 points in two chunks of 4 (the second padded).
SWEEP_ARGS = ["--param", "k", "--from", "0.8", "--to", "3", "--num", "6", "--length", "2.5", "--chunk-size", "4",
              "--json"]


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _env(devices):
    env = dict(os.environ, JAX_PLATFORMS="cpu", XLA_FLAGS=f"--xla_force_host_platform_device_count={devices}")
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(HERE.parent), str(HERE), env.get("PYTHONPATH")]))
    return env


def _run_together(commands):
    """Start every (argv, devices) at once; their (returncode, stdout, stderr), all within WAIT_S."""
    procs = [subprocess.Popen(argv, env=_env(devices), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for argv, devices in commands]
    try:
        outs = [p.communicate(timeout=WAIT_S) for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.communicate()
    return [(p.returncode, out, err) for p, (out, err) in zip(procs, outs)]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The reference process, two joined worker processes and two joined ``rippljax sweep`` processes."""
    tmp = tmp_path_factory.mktemp("distributed")
    api, cli = f"127.0.0.1:{_free_port()}", f"127.0.0.1:{_free_port()}"
    worker = [sys.executable, str(WORKER)]
    sweep = [sys.executable, "-m", "rippljax", "sweep", *SWEEP_ARGS, "--coordinator", cli, "--num-processes", "2",
             "--process-timeout", "60", "--process-id"]
    done = _run_together([
        ([*worker, str(tmp / "reference.npz"), "reference", *SWEEP_ARGS], 2),
        ([*worker, str(tmp / "p0.npz"), "join", api, "2", "0"], 1),
        ([*worker, str(tmp / "p1.npz"), "join", api, "2", "1"], 1),
        ([*sweep, "0"], 1),
        ([*sweep, "1"], 1),
    ])
    for code, _, err in done[:3]:
        assert code == 0, err[-2000:]
    load = lambda name: dict(np.load(tmp / name))  # noqa: E731
    return {"reference": load("reference.npz"), "processes": [load("p0.npz"), load("p1.npz")], "cli": done[3:]}


def test_two_processes_share_the_devices(runs):
    # every chunk (sweep: two, master curves: one) spans both processes' devices, one of them local
    for rank in runs["processes"]:
        assert (int(rank["process_count"]), int(rank["device_count"]), int(rank["local_device_count"])) == (2, 2, 1)
        np.testing.assert_array_equal(rank["chunk_devices"], [[2, 1]] * 3)
    ref = runs["reference"]
    assert (int(ref["process_count"]), int(ref["device_count"])) == (1, 2)
    np.testing.assert_array_equal(ref["chunk_devices"], [[2, 2]] * 3)


@pytest.mark.parametrize("table", ["sweep", "master"])
def test_two_processes_equal_one_bit_for_bit(runs, table):
    ref = runs["reference"]
    names = [name for name in ref if name.startswith(f"{table}_")]
    assert len(names) >= 6
    # the scenes cross the onset: the comparison covers rippled lines (finite λ) and flat ones (NaN λ)
    assert ref[f"{table}_rippled"].any() and not ref[f"{table}_rippled"].all()
    for rank in runs["processes"]:  # each process holds every line, not only its own shards
        assert sorted(n for n in rank if n.startswith(f"{table}_")) == sorted(names)
        for name in names:
            assert ref[name].dtype == rank[name].dtype, name
            np.testing.assert_array_equal(rank[name], ref[name], err_msg=name, strict=True)


def test_two_rippljax_sweep_processes_print_the_one_process_json(runs):
    ref = runs["reference"]
    assert int(ref["cli_code"]) == 0
    expected = str(ref["cli_stdout"])
    assert len(json.loads(expected)) == 6
    (code0, out0, err0), (code1, out1, err1) = runs["cli"]
    assert (code0, code1) == (0, 0), (err0[-1000:], err1[-1000:])
    assert out0 == expected  # the same text: every printed float the same to the last digit
    assert out1 == ""  # process 1 computes its shards and writes nothing


@pytest.mark.parametrize("flags, named", [
    (["--coordinator", "127.0.0.1:1234", "--num-processes", "2"], "--coordinator, --num-processes, --process-id"),
    (["--coordinator", "127.0.0.1", "--num-processes", "2", "--process-id", "0"], "--coordinator"),
    (["--coordinator", "127.0.0.1:70000", "--num-processes", "2", "--process-id", "0"], "--coordinator"),
    (["--coordinator", "127.0.0.1:1234", "--num-processes", "0", "--process-id", "0"], "--num-processes"),
    (["--coordinator", "127.0.0.1:1234", "--num-processes", "2", "--process-id", "2"], "--process-id"),
    (["--coordinator", "127.0.0.1:1234", "--num-processes", "2", "--process-id", "-1"], "--process-id"),
    (["--coordinator", "127.0.0.1:1234", "--num-processes", "2", "--process-id", "1", "--process-timeout", "0"],
     "--process-timeout"),
])
def test_bad_process_flags_exit_2_naming_the_flag(flags, named, capsys, monkeypatch):
    monkeypatch.setenv("XLA_FLAGS", "--xla_force_host_platform_device_count=1")  # main() would set it
    assert main(["sweep", *SWEEP_ARGS, *flags]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"rippljax: error: {named}") and err.count("\n") == 1, err


@pytest.mark.parametrize("args, named", [
    (("127.0.0.1", 2, 0), "coordinator_address"),
    (("127.0.0.1:0", 2, 0), "coordinator_address"),
    (("127.0.0.1:1234", 0, 0), "num_processes"),
    (("127.0.0.1:1234", 2.0, 0), "num_processes"),
    (("127.0.0.1:1234", 2, 2), "process_id"),
    (("127.0.0.1:1234", 2, True), "process_id"),
])
def test_bad_process_arguments_raise_naming_them(args, named):
    from rippljax import distributed

    with pytest.raises(ValueError, match=f"^{named}: "):
        distributed.start(*args, timeout_s=5)
    with pytest.raises(ValueError, match="^timeout_s: "):
        distributed.check_arguments("127.0.0.1:1234", 2, 1, timeout_s=0)
