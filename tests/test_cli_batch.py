"""End-to-end tests of ``fmu-moda batch`` (the command line): a batch killed
with SIGKILL and run again, bad options and studies, a foreign OUTDIR."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from batch_studies import GRID, study_file
from junit_checks import read_junit

pytestmark = pytest.mark.slow


def test_a_batch_killed_part_way_computes_exactly_the_missing_cases_again(project_copy):
    study_path = study_file(
        project_copy,
        """study: killed
workflow: quarter_car_tire_deflection.yaml
vary:
  Suspension.k_s: {from: 8000, to: 32000, num: 8, scale: log}
""",
    )
    out = project_copy / "out"
    command = [
        sys.executable,
        "-m",
        "fmu_moda.cli",
        "batch",
        "--quiet",
        "--workers",
        "2",
        str(study_path),
        "-o",
        str(out),
    ]
    batch = subprocess.Popen(command, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and batch.poll() is None:
        if len(list((out / "cases").glob("[0-9a-f]*"))) >= 2:
            break
        time.sleep(0.05)
    os.kill(batch.pid, signal.SIGKILL)
    batch.wait()
    done_before = {p.name for p in (out / "cases").iterdir() if not p.name.startswith(".")}
    assert 2 <= len(done_before) < 8
    for case in done_before:  # what is there is whole
        json.loads((out / "cases" / case / "deduction.json").read_text())
    results = project_copy / "results.xml"
    rerun = subprocess.run(command + ["--json", "--junit", str(results)], capture_output=True, text=True)
    assert rerun.returncode == 0, rerun.stderr
    summary = json.loads(rerun.stdout)
    statuses = {row["case"]: row["status"] for row in summary["cases"]}
    assert {case for case, status in statuses.items() if status == "skipped"} == done_before
    assert sum(status == "done" for status in statuses.values()) == 8 - len(done_before)
    assert not [p for p in (out / "cases").iterdir() if p.name.startswith(".")]  # no half-written case
    # --junit: one test suite per case, named by its id, the skipped ones included;
    # no gate set, so each holds only its passed deduction.
    suites = {suite.name: suite for suite in read_junit(results)}
    assert set(suites) == set(statuses)
    assert all([case.name for case in suite] == ["deduction"] for suite in suites.values())
    assert all(suite.tests == 1 and suite.failures == suite.errors == 0 for suite in suites.values())


@pytest.mark.parametrize(
    "arguments, message",
    [
        (["--workers", "0"], "--workers 0: give at least 1 worker process"),
        (["--task-timeout", "-1"], "--task-timeout -1: give the seconds an FMU may take"),
        (["--workers", "2", "--scheduler", "tcp://localhost:1"], "give one of the two"),
    ],
)
def test_bad_options_are_one_line_and_exit_2(project_copy, arguments, message):
    study_path = study_file(project_copy, GRID)
    done = subprocess.run(
        [sys.executable, "-m", "fmu_moda.cli", "batch", *arguments, str(study_path), "-o", str(project_copy / "out")],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 2 and "Traceback" not in done.stderr
    (line,) = done.stderr.strip().splitlines()
    assert line.startswith("fmu-moda: error: ") and message in line


def test_a_bad_study_is_one_line_exit_2_and_runs_nothing(project_copy):
    study_path = study_file(
        project_copy, "study: x\nworkflow: quarter_car_tire_deflection.yaml\nvary:\n  Suspension.k_z: [1, 2]\n"
    )
    done = subprocess.run(
        [sys.executable, "-m", "fmu_moda.cli", "batch", str(study_path), "-o", str(project_copy / "out")],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert (
        done.stderr.count("\n") == 1 and "study.yaml:4: vary.Suspension.k_z: Suspension has no parameter" in done.stderr
    )
    assert not (project_copy / "out").exists()


def test_an_outdir_with_other_files_is_refused(project_copy):
    out = project_copy / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    done = subprocess.run(
        [sys.executable, "-m", "fmu_moda.cli", "batch", str(study_file(project_copy, GRID)), "-o", str(out)],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 2 and "holds 'notes.txt' and is not a study folder of fmu-moda's" in done.stderr
    assert (out / "notes.txt").read_text() == "mine" and sorted(p.name for p in out.iterdir()) == ["notes.txt"]


# --------------------------------------------------------------------------- before the first case


def batch(project_copy, *arguments, study=GRID, environment=None):
    """``fmu-moda batch`` on ``study`` into OUTDIR ``out``: the completed process."""
    return subprocess.run(
        [
            sys.executable,
            "-m",
            "fmu_moda.cli",
            "batch",
            *arguments,
            str(study_file(project_copy, study)),
            "-o",
            str(project_copy / "out"),
        ],
        capture_output=True,
        text=True,
        env={**os.environ, **(environment or {})},
        timeout=120,
    )


def one_line(done, progress: str | None = None) -> str:
    """The one error line of a refused batch, after the ``progress`` line if given."""
    assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr
    lines = done.stderr.strip().splitlines()
    if progress is not None:
        assert lines[0] == progress
        lines = lines[1:]
    (line,) = lines
    assert line.startswith("fmu-moda: error: ")
    return line


def test_more_workers_than_the_machine_runs_are_refused(project_copy):
    from fmu_moda.batch.cluster import max_workers

    line = one_line(batch(project_copy, "--workers", "10000"))
    assert f"--workers 10000: this machine runs at most {max_workers()} worker processes" in line
    assert not (project_copy / "out").exists()


def test_a_negative_seed_is_exit_2_naming_the_line(project_copy):
    line = one_line(
        batch(
            project_copy,
            study="study: x\nworkflow: quarter_car_tire_deflection.yaml\nvary:\n"
            "  Suspension.k_s: {from: 8000, to: 32000, num: 2}\n"
            "sampling: {method: latin-hypercube, samples: 2, seed: -5}\n",
        )
    )
    assert line.endswith("study.yaml:5: sampling.seed: must be a whole number, at least 0, not the number -5")


@pytest.mark.parametrize(
    "address, why",
    [
        ("nonsense", "the port is missing"),
        ("tcp://", "the host and port are missing"),
        ("inproc://x", "'inproc://' is not a scheme fmu-moda reaches a scheduler by"),
        ("tcp://[::1", "the IPv6 host has no closing ']'"),
        ("tcp://localhost:0", "'0' is not a port (1 to 65535)"),
        ("tcp://::1:8786", "an IPv6 host needs brackets, e.g. tcp://[::1]:8786"),
    ],
)
def test_a_bad_scheduler_address_is_one_line_and_writes_nothing(project_copy, address, why):
    line = one_line(batch(project_copy, "--scheduler", address))
    assert line.startswith(
        f"fmu-moda: error: --scheduler {address}: {why}; give a Dask scheduler's address, tcp://HOST:PORT"
    )
    assert not (project_copy / "out").exists()


def test_a_tls_scheduler_without_certificates_is_refused_before_it_is_reached(project_copy):
    line = one_line(batch(project_copy, "--scheduler", "tls://127.0.0.1:8786"))
    assert "a tls:// scheduler needs Dask's TLS certificates, and none are configured" in line
    assert not (project_copy / "out").exists()


def test_an_unreachable_scheduler_writes_nothing_and_names_the_address(project_copy):
    import socket

    with socket.socket() as closed:  # a local port that nothing listens on
        closed.bind(("127.0.0.1", 0))
        port = closed.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    line = one_line(
        batch(project_copy, "--scheduler", address, environment={"DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "2s"}),
        f"connecting to the Dask scheduler at {address} ...",  # said while it waits for an answer
    )
    assert f"--scheduler {address}: no Dask scheduler answered: nothing listens there (connection refused" in line
    assert not (project_copy / "out").exists()


def test_a_silent_server_fails_within_the_connect_timeout(project_copy):
    import socket

    with socket.socket() as silent:  # accepts connections (the backlog) and never answers
        silent.bind(("127.0.0.1", 0))
        silent.listen()
        address = f"tcp://127.0.0.1:{silent.getsockname()[1]}"
        started = time.monotonic()
        done = batch(
            project_copy, "--scheduler", address, environment={"DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "2s"}
        )
        seconds = time.monotonic() - started
    line = one_line(done, f"connecting to the Dask scheduler at {address} ...")
    assert (
        f"--scheduler {address}: a server there accepted the connection but did not answer as a Dask "
        "scheduler within 2 s" in line
    )
    assert seconds < 60  # Python's start and the study's validation, and 2 s (it was 166 s)
    assert not (project_copy / "out").exists()


def test_a_log_gets_plain_progress_lines_and_the_dashboard_when_asked(project_copy):
    # stderr is a pipe here, as in a CI job: no bar redraws; the dashboard unless left out.
    study_path = study_file(project_copy, GRID)
    command = [sys.executable, "-m", "fmu_moda.cli", "batch", str(study_path), "-o", str(project_copy / "out")]
    plain = subprocess.run([*command, "--workers", "1", "--no-dashboard"], capture_output=True, text=True, timeout=600)
    assert plain.returncode == 0, plain.stderr
    assert "\r" not in plain.stderr and "\x1b" not in plain.stderr
    lines = plain.stderr.splitlines()
    assert lines[0] == "starting a local Dask cluster of 1 worker process ..."
    assert lines[1] == "cases 0/3 (0 done, 0 failed, 0 skipped)"
    assert lines[-2].startswith("cases 3/3 (3 done, 0 failed, 0 skipped) in ")
    assert lines[-1] == f"wrote {project_copy / 'out' / 'study.html'}"  # the page to open, last
    assert not any("dashboard" in line for line in lines)
    asked = subprocess.run([*command, "--force"], capture_output=True, text=True, timeout=600)
    assert asked.returncode == 0, asked.stderr
    [said] = [line for line in asked.stderr.splitlines() if "dashboard" in line]
    assert said.startswith("Dask dashboard: http://") and said.endswith("/status")


#: Runs a command in a process group of its own, as a child subreaper: whatever
#: the command leaves running when it ends is handed to this process (not to
#: init), so that it is seen whether it ends a moment later or not. Prints the
#: exit code and those processes, and any left in the command's group, as JSON.
OUTLIVED = r"""
import ctypes, json, os, signal, subprocess, sys, time
PR_SET_CHILD_SUBREAPER = 36
if ctypes.CDLL(None, use_errno=True).prctl(PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0) != 0:
    sys.exit("prctl failed")
with open(sys.argv[1], "w") as errors:
    command = subprocess.Popen(sys.argv[2:], stdout=subprocess.DEVNULL, stderr=errors, start_new_session=True)
    code = command.wait()
left, orphans = [], []
for entry in os.listdir("/proc"):
    try:
        with open(f"/proc/{entry}/stat", "rb") as stat:
            fields = stat.read().rsplit(b")", 1)[1].split()
        with open(f"/proc/{entry}/cmdline", "rb") as line:
            name = line.read().replace(b"\0", b" ").decode(errors="replace")[:160]
        if not name:  # a process ending, or ended (a zombie)
            with open(f"/proc/{entry}/comm") as comm:
                name = f"[{comm.read().strip()}]"
    except (OSError, ValueError):
        continue
    if int(fields[1]) == os.getpid() or int(fields[2]) == command.pid:  # an orphan, or in the group
        left.append(f"{entry} ({fields[0].decode()}) {name}")
        orphans += [int(entry)] if int(fields[1]) == os.getpid() else []
deadline = time.monotonic() + 60  # then reap the orphans as they end, killed after a minute
while orphans:
    for pid in list(orphans):
        if os.waitpid(pid, os.WNOHANG)[0] == pid:
            orphans.remove(pid)
        elif time.monotonic() > deadline:
            os.kill(pid, signal.SIGKILL)
    time.sleep(0.05)
print(json.dumps({"code": code, "left": left}))
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="a child subreaper is Linux's")
@pytest.mark.parametrize("workers", ["1", "2"])
def test_no_process_of_a_batch_outlives_the_command(project_copy, workers):
    # A new cache (project_copy's): the workers' FMU hosts linearise. With the
    # dashboard and the figures, whose drawers are processes too. Every process
    # the command started, in its process group or in a session of its own (an
    # FMU host), has ended when it returns: none is handed on as an orphan.
    study_path = study_file(project_copy, GRID)
    command = [sys.executable, "-m", "fmu_moda.cli", "batch", "--workers", workers, "--dashboard"]
    command += [str(study_path), "-o", str(project_copy / "out")]
    stderr_file = project_copy / "stderr.txt"
    run = subprocess.run(
        [sys.executable, "-c", OUTLIVED, str(stderr_file), *command], capture_output=True, text=True, timeout=600
    )
    assert run.returncode == 0, run.stderr
    outcome = json.loads(run.stdout)
    stderr = stderr_file.read_text()
    assert outcome["code"] == 0, stderr
    assert "3 done" in stderr.splitlines()[-2]
    assert outcome["left"] == []
