"""The command line at its edges: bad arguments, unwritable or shared output folders, signals.

Every case runs the real console entry point in a subprocess and checks the exit status
(2 for bad input, 130 for SIGINT), one line of error naming the argument or folder, no
traceback, and that nothing was left half-written. The Monte-Carlo command's own edges are in
tests/scenarios/test_montecarlo_edges.py.
"""

from __future__ import annotations

import os
import signal
import stat
import subprocess
import sys
import time

import pytest

from ffsms_drake.common.io import atomic_output_dir, exclusive_lock

CLI = [sys.executable, "-m", "ffsms_drake.cli"]
QUICK = ["--plant", "analytic", "--t-final", "0.01"]


def _cli(*args, cwd, timeout=120):
    return subprocess.run([*CLI, *args], cwd=cwd, capture_output=True, text=True, timeout=timeout)


def _one_line_error(r, code, fragment):
    assert r.returncode == code, r.stderr
    assert "Traceback" not in r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    assert fragment in lines[0]


BAD = [
    (["run", "example", "--out", "/proc/ffsms_result"], "cannot write in /proc"),
    (["run", "example", "--out", "afile/res", *QUICK], "cannot create afile"),
    (["run", "example", "--out", "a" * 250, *QUICK], "the name is too long"),
    (["run", "all", "--out", "full", *QUICK], "exists and is not empty"),
    (["run", "s1", "--out", "r", "--t-final", "inf"], "--t-final must be a finite number > 0"),
    (["run", "s1", "--out", "r", "--t-final", "nan"], "--t-final must be a finite number > 0"),
    (["run", "s1", "--out", "r", "--t-final", "-1"], "--t-final must be a finite number > 0"),
    (["run", "nope", "--out", "r"], "unknown scenario 'nope'"),
    (["run", "missing.yaml", "--out", "r"], "scenario file missing.yaml does not exist"),
    (["mpc-design", "--omega-n", "1e6"], "--omega-n must be in (0, 1000]"),
    (["mpc-design", "--R", "1e-30"], "--R must be in [1e-12, 1e+12]"),
    (["mpc-design", "--kp", "-5", "--kd", "1"], "--kp must be in [0, 1e+06]"),
    (["mpc-design", "--N", "100000"], "--N must be an integer in [1, 100]"),
    (["mpc-design", "--Tp", "1e9"], "--Tp must be in (0, 1000]"),
    (["mpc-design", "--p", "0"], "--p must be a positive finite number"),
    (["model", "--q", "1", "2", "nan"], "--q, --qdot and --theta0 must be finite numbers"),
    (["model", "--q", "1", "2", "3", "--params", "missing.yaml"], "missing.yaml does not exist"),
    (["workspace", "--out", "/sys/ws"], "cannot write in /sys"),
    (["workspace", "--out", "ws", "--run", "missing_run"], "--run: missing_run/timeseries.npz does not exist"),
    (["report", "--out", "missing_dir"], "missing_dir is not a folder"),
    (["msd", "--out", "/proc/msd"], "cannot write in /proc"),
]


@pytest.mark.parametrize("args, fragment", BAD, ids=[" ".join(a)[:60] for a, _ in BAD])
def test_edges_bad_invocation_is_one_line_with_exit_2(tmp_path, args, fragment):
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "keep.txt").write_text("x")
    (tmp_path / "afile").write_text("x")
    before = sorted(p.name for p in tmp_path.iterdir())
    r = _cli(*args, cwd=tmp_path)
    _one_line_error(r, 2, fragment)
    # nothing written: no result folder, no hidden temporary sibling, no lock file
    after = sorted(p.name for p in tmp_path.iterdir())
    assert after == before


def test_edges_second_writer_of_one_folder_is_refused(tmp_path):
    with exclusive_lock(tmp_path / "res"):
        r = _cli("run", "example", "--out", "res", *QUICK, cwd=tmp_path)
    _one_line_error(r, 2, "is being written by another process")
    assert not (tmp_path / "res").exists()


def test_edges_run_all_holds_the_folder_lock(tmp_path):
    with exclusive_lock(tmp_path / "all"):
        r = _cli("run", "all", "--out", "all", *QUICK, cwd=tmp_path)
    _one_line_error(r, 2, "is being written by another process")


def test_edges_a_killed_runs_temporary_folder_is_removed_and_said(tmp_path):
    stale = tmp_path / ".res.k1ll3d00.tmp"
    stale.mkdir()
    (stale / "half.png").write_bytes(b"\x89PNG")
    r = _cli("workspace", "--out", "res", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert f"removed {stale.name}" in r.stderr.replace(str(tmp_path) + os.sep, "")
    assert not stale.exists() and (tmp_path / "res" / "workspace.json").is_file()


def test_edges_results_follow_the_umask(tmp_path):
    r = subprocess.run(["sh", "-c", f"umask 027 && exec {sys.executable} -m ffsms_drake.cli workspace --out res"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert stat.S_IMODE((tmp_path / "res").stat().st_mode) == 0o750
    assert stat.S_IMODE((tmp_path / "res" / "workspace.json").stat().st_mode) == 0o640


def test_edges_atomic_file_follows_the_umask(tmp_path):
    from ffsms_drake.common.io import write_text_atomic

    old = os.umask(0o022)
    try:
        path = write_text_atomic(tmp_path / "a.txt", "x")
        with atomic_output_dir(tmp_path / "d") as d:
            (d / "f").write_text("y")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644
    assert stat.S_IMODE((tmp_path / "d").stat().st_mode) == 0o755


def test_edges_report_warns_about_missing_scenarios(tmp_path):
    r = _cli("run", "all", "--out", "all", *QUICK, "--montecarlo-samples", "4", "--no-sampling-study", "--comparison-samples", "1",
             cwd=tmp_path, timeout=300)
    assert r.returncode == 0, r.stderr
    manifest = (tmp_path / "all" / "run_all.json").read_text()
    assert '"complete": true' in manifest
    import shutil

    shutil.rmtree(tmp_path / "all" / "s3")
    r = _cli("report", "--out", "all", cwd=tmp_path)
    assert r.returncode == 0
    assert "warning: no results for s3" in r.stderr and "Traceback" not in r.stderr


@pytest.mark.parametrize("sig, code, word", [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")])
def test_edges_signal_ends_a_run_with_one_line_and_no_leftovers(tmp_path, sig, code, word):
    # as a foreground command has it: a shell starts background jobs with SIGINT ignored (nohup, '&'),
    # and a command started so rightly keeps ignoring it
    p = subprocess.Popen([*CLI, "run", "s1", "--out", "res", "--plant", "multibody"], cwd=tmp_path,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + 120
    while not list(tmp_path.glob(".res.*.tmp")):  # wait until the run writes its temporary folder
        assert p.poll() is None and time.time() < deadline, p.stderr.read() if p.poll() is not None else "timeout"
        time.sleep(0.05)
    time.sleep(0.5)
    p.send_signal(sig)
    _, err = p.communicate(timeout=120)
    assert p.returncode == code, err
    assert "Traceback" not in err and len([ln for ln in err.splitlines() if ln.strip()]) == 1
    assert word in err
    assert not (tmp_path / "res").exists() and not list(tmp_path.glob(".res.*.tmp"))


def test_edges_a_failure_after_a_signal_is_reported_as_the_signal(monkeypatch, capsys):
    """pybind11 can turn the KeyboardInterrupt of a SIGINT landing inside a calc method's argument
    conversion into a TypeError: the command still ends as interrupted (130), in one line."""
    import importlib

    cli_main = importlib.import_module("ffsms_drake.cli.main")  # the module (the package exports its main())

    def failing_run(args):
        cli_main._RECEIVED.append(signal.SIGINT)  # what the handler records before it raises
        raise TypeError("SetFromVector(): incompatible function arguments")

    monkeypatch.setattr(cli_main, "build_parser", lambda: _parser_running(failing_run))
    assert cli_main.main([]) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["ffsms-drake stub: interrupted; nothing half-written was left"]
    cli_main._RECEIVED.clear()

    def ok_failure(args):
        raise TypeError("a real failure")

    monkeypatch.setattr(cli_main, "build_parser", lambda: _parser_running(ok_failure))
    assert cli_main.main([]) == 1  # no signal: a failed run, as before
    assert "failed: TypeError: a real failure" in capsys.readouterr().err


def _parser_running(func):
    import argparse

    p = argparse.ArgumentParser()
    p.set_defaults(func=func, command="stub")
    return p


def test_edges_a_signal_whose_exception_was_lost_commits_nothing(tmp_path):
    """A signal recorded by the handlers whose KeyboardInterrupt a C++ call lost (pybind11 can take it
    for a failed argument conversion): the run's block ends normally, yet nothing is committed and the
    interrupt is raised where the results would be renamed into place."""
    from ffsms_drake.common.io import atomic_output_dir
    from ffsms_drake.common.signals import RECEIVED, Terminated

    out = tmp_path / "res"
    try:
        for sig, raised in ((signal.SIGINT, KeyboardInterrupt), (signal.SIGTERM, Terminated)):
            RECEIVED[:] = [sig]
            with pytest.raises(raised):
                with atomic_output_dir(out) as tmp:
                    (tmp / "metrics.json").write_text("{}")
            assert not out.exists() and not list(tmp_path.glob(".res.*"))
        RECEIVED.clear()  # without a signal the same block commits
        with atomic_output_dir(out) as tmp:
            (tmp / "metrics.json").write_text("{}")
        assert (out / "metrics.json").is_file()
    finally:
        RECEIVED.clear()
