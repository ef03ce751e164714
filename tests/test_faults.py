"""Faults under load: a full disk while a checkpoint or a result is written, and two processes writing one
output folder (``crane_mjx.files.FolderLock``)."""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys

import numpy as np
import pytest
from conftest import TINY

from crane_mjx import files
from crane_mjx.errors import FolderInUse, OutputError
from crane_mjx.learn import checkpoint, train

HOLD = """
import sys, time
from crane_mjx import files
lock = files.FolderLock(sys.argv[1], "training run").acquire("holder " + sys.argv[1])
print("held", flush=True)
time.sleep(600)
"""


def _holder(folder) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-c", HOLD, str(folder)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "held"
    return proc


def _fake_params():
    """(normalizer, policy, value) as a run's checkpoint holds them, a few numbers each."""
    from crane_mjx.learn._brax import running_statistics, specs

    normalizer = running_statistics.init_state(specs.Array((3,), np.dtype("float32")))
    return normalizer, {"w": np.ones(4, np.float32)}, {"w": np.zeros(2, np.float32)}


def test_a_full_disk_during_a_checkpoint_is_one_error_naming_the_last_complete_one(tmp_path, monkeypatch):
    import shutil

    params = _fake_params()
    checkpoint.save(tmp_path, 100, params, {"eval/episode_success_at_done": 0.5}, 1.0)
    usage = shutil.disk_usage(tmp_path)
    monkeypatch.setattr(shutil, "disk_usage", lambda path: usage._replace(free=1000))
    with pytest.raises(OutputError) as err:
        checkpoint.save(tmp_path, 200, params, {"eval/episode_success_at_done": 0.75}, 2.0)
    line = str(err.value)
    assert "No space left on device" in line and "checkpoints/200" in line
    assert "the last complete checkpoint is step 100" in line and "\n" not in line
    assert not (tmp_path / "checkpoints" / "200").exists()  # the partial checkpoint is gone
    assert checkpoint.complete_steps(tmp_path) == [100] and checkpoint.read_best(tmp_path)["step"] == 100


def test_a_write_that_fails_names_the_file_and_the_cause_and_leaves_no_temporary(tmp_path, monkeypatch):
    def full(fd, data):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", lambda fd: full(fd, b""))
    with pytest.raises(OutputError, match=r"cannot write .*summary.json: No space left on device"):
        files.write_json(tmp_path / "summary.json", {"a": 1})
    assert list(tmp_path.iterdir()) == []


def test_an_incomplete_checkpoint_is_removed_at_the_next_start(tmp_path):
    checkpoint.save(tmp_path, 100, _fake_params(), {"eval/episode_success_at_done": 0.5}, 1.0)
    partial = tmp_path / "checkpoints" / "200" / "params.orbax-checkpoint-tmp"
    partial.mkdir(parents=True)
    assert checkpoint.remove_incomplete(tmp_path) == [tmp_path / "checkpoints" / "200"]
    assert sorted(p.name for p in (tmp_path / "checkpoints").iterdir()) == ["100", "best.json"]


def test_a_second_training_process_on_a_run_folder_is_refused_naming_the_holder(tmp_path, capsys):
    """A real second process holds the folder: train refuses in one line (pid, host, command) before it compiles,
    with or without --resume or --dry-run; after a kill -9 of the holder the folder is free again."""
    from crane_mjx import _xla

    run = tmp_path / "run"
    holder = _holder(run)
    try:
        counter = _xla.CompilationCounter()
        for extra in ([], ["--resume"], ["--dry-run"]):
            assert train.main([*TINY, "--backend", "native", "--logdir", str(run), *extra]) == 2
            lines = capsys.readouterr().err.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith(f"error: {run} is in use by process {holder.pid} on host")
            assert f"holder {run}" in lines[0]
        assert counter.lowerings == 0
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait(timeout=30)
    files.FolderLock(run).check()  # the OS released the killed holder's lock
    assert train.main([*TINY, "--backend", "native", "--logdir", str(run), "--dry-run"]) == 0


def test_one_process_takes_a_folder_lock_once(tmp_path):
    lock = files.FolderLock(tmp_path / "out", "study").acquire("first")
    with pytest.raises(FolderInUse, match=f"process {os.getpid()} .*first"):
        files.FolderLock(tmp_path / "out", "study").acquire("second")
    lock.release()
    with files.FolderLock(tmp_path / "out", "study") as again:
        with pytest.raises(FolderInUse):  # LOCK_NB: a held folder is refused at once, never waited for
            files.FolderLock(tmp_path / "out").check()
    assert again._fd is None
    files.FolderLock(tmp_path / "out").check()


def test_a_command_whose_result_cannot_be_written_ends_in_one_line(capsys):
    from crane_mjx import cli

    def main(argv=None):
        files.write_json("/proc/crane_mjx_cannot_write_here.json", {"a": 1})  # /proc refuses new files
        return 0

    assert cli.run_main(main) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: cannot write /proc/crane_mjx_cannot_write_here.json: ")
    assert "run the command again" in err[0]


def test_a_training_that_cannot_write_its_summary_names_the_last_complete_checkpoint(tmp_path):
    checkpoint.save(tmp_path, 100, _fake_params(), {"eval/episode_success_at_done": 0.5}, 1.0)
    err = OutputError(f"cannot write {tmp_path}/train_summary.json: No space left on device")
    line = train.full_disk_line(err, tmp_path)
    assert line.startswith(f"cannot write {tmp_path}/train_summary.json: No space left on device; ")
    assert "the last complete checkpoint is step 100; free space, then run the same command with --resume" in line
    checkpoint_line = train.full_disk_line(
        OutputError("cannot write x; the last complete checkpoint is step 7"), tmp_path
    )
    assert checkpoint_line.count("complete checkpoint") == 1
