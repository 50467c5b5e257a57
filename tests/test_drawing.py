"""Tests of the figures drawn in child processes (fmu_moda.bundle.drawing).

The oracle is the same figure drawn in this process: the PNG bytes are
equal, as matplotlib's Agg output depends only on the figure and the
library's version.
"""

import os
import signal
import subprocess
import sys
import time

import pytest

from fmu_moda.bundle import drawing
from fmu_moda.errors import UserError
from fmu_moda.moda.linear_model import LinearModel

needs_two_cores = pytest.mark.skipif(drawing.drawers_wanted() == 0, reason="one core: figures are drawn here")


def lag(gain, pole, name):
    return LinearModel([[-pole]], [[1.0]], [[gain]], [[0.0]], ["x"], ["u"], ["y"], name=name)


def jobs(folder):
    full, deduced = lag(1.0, 1.0, "full"), lag(2.0, 2.0, "deduced")
    return [
        ("bode_figure", (full, deduced, "u", "y", 10.0, folder / "bode.png"), {}),
        ("pole_zero_figure", (full, deduced, "u", "y", folder / "pole_zero.png"), {"froi": 10.0}),
    ]


@needs_two_cores
def test_figures_drawn_by_the_drawers_are_those_drawn_here(tmp_path):
    (tmp_path / "here").mkdir()
    (tmp_path / "there").mkdir()
    for job in jobs(tmp_path / "here"):
        drawing._call(job)  # drawn in this process
    written = drawing.start(jobs(tmp_path / "there")).wait()
    assert written == [tmp_path / "there" / "bode.png", tmp_path / "there" / "pole_zero.png"]
    assert drawing._drawers  # they were drawn by child processes
    for name in ("bode.png", "pole_zero.png"):
        assert (tmp_path / "there" / name).read_bytes() == (tmp_path / "here" / name).read_bytes()


def test_a_figure_is_drawn_in_matplotlibs_default_style_whatever_this_process_set(tmp_path):
    # The figure cache (fmu_moda.bundle.figure_cache) keys a figure by what
    # it is given and the code that draws it: a style must not change it.
    import matplotlib

    from fmu_moda.bundle import bode

    for name in ("default", "styled", "unpinned"):
        (tmp_path / name).mkdir()
    for job in jobs(tmp_path / "default"):
        drawing._call(job)
    style = {"axes.facecolor": "#ffeeee", "font.family": "serif"}  # each changes these figures if applied
    with matplotlib.rc_context(style):
        for job in jobs(tmp_path / "styled"):
            drawing._call(job)
        assert matplotlib.rcParams["axes.facecolor"] == "#ffeeee"  # the process's style is put back
        _, arguments, keywords = jobs(tmp_path / "unpinned")[0]
        bode.bode_figure(*arguments, **keywords)  # called directly: the style applies
    for name in ("bode.png", "pole_zero.png"):
        assert (tmp_path / "styled" / name).read_bytes() == (tmp_path / "default" / name).read_bytes()
    assert (tmp_path / "unpinned" / "bode.png").read_bytes() != (tmp_path / "default" / "bode.png").read_bytes()


@needs_two_cores
def test_the_drawers_draw_in_the_default_style_whatever_a_matplotlibrc_says(tmp_path, monkeypatch):
    (tmp_path / "default").mkdir()
    (tmp_path / "there").mkdir()
    for job in jobs(tmp_path / "default"):
        drawing._call(job)
    rc = tmp_path / "matplotlibrc"
    rc.write_text("axes.facecolor: ffeeee\nfont.family: serif\n")  # each changes these figures if applied
    monkeypatch.setenv("MATPLOTLIBRC", str(rc))
    drawing.shutdown()  # new drawers, which read it
    try:
        drawing.start(jobs(tmp_path / "there")).wait()
    finally:
        drawing.shutdown()
    for name in ("bode.png", "pole_zero.png"):
        assert (tmp_path / "there" / name).read_bytes() == (tmp_path / "default" / name).read_bytes()


@needs_two_cores
@pytest.mark.skipif(not os.path.isdir("/proc"), reason="reads the drawers' environment from /proc")
def test_the_drawers_compute_with_one_blas_thread_and_so_does_the_bundle_while_they_draw(tmp_path):
    # Side by side with each other and the parent, a BLAS thread per core
    # in every process oversubscribes the cores (fmu_moda.bundle.drawing).
    from threadpoolctl import threadpool_info

    from fmu_moda.bundle.writer import _sharing_cores

    drawing.start(jobs(tmp_path)).wait()
    for drawer in drawing._drawers:
        environment = open(f"/proc/{drawer.process.pid}/environ", "rb").read().split(b"\0")
        assert b"OPENBLAS_NUM_THREADS=1" in environment and b"OMP_NUM_THREADS=1" in environment

    def threads():
        return {
            library["filepath"]: library["num_threads"]
            for library in threadpool_info()
            if library["user_api"] == "blas"
        }

    before = threads()
    with _sharing_cores(draw_figures=True):
        assert set(threads().values()) == {1}
    assert threads() == before
    with _sharing_cores(draw_figures=False):  # alone, the bundle keeps what it had
        assert threads() == before


@needs_two_cores
@pytest.mark.skipif(not os.path.isdir("/proc"), reason="reads the drawers' memory maps from /proc")
def test_drawers_given_prepared_pairs_never_load_scipy(tmp_path):
    # The bundle sends each pair with its poles and zeros computed, so the
    # drawers' start (on the main job's critical path) skips scipy.
    from fmu_moda.moda.frequency_response import pairs

    full, deduced = lag(1.0, 1.0, "full"), lag(2.0, 2.0, "deduced")
    pair = tuple(system.with_roots() for system in pairs(full, deduced)["u", "y"])
    drawing.shutdown()  # new drawers: earlier tests' figures may have loaded it
    drawing.start(
        [
            ("bode_figure", (full, deduced, "u", "y", 10.0, tmp_path / "bode.png"), {"pair": pair}),
            ("pole_zero_figure", (full, deduced, "u", "y", tmp_path / "pole_zero.png"), {"froi": 10.0, "pair": pair}),
        ]
    ).wait()
    for drawer in drawing._drawers:
        maps = open(f"/proc/{drawer.process.pid}/maps").read()
        assert "matplotlib" in maps and f"{os.sep}scipy{os.sep}" not in maps
    # Without the roots, a drawer computes the zeros, and loads scipy: the oracle of the test.
    drawing.start([("pole_zero_figure", (full, deduced, "u", "y", tmp_path / "again.png"), {})]).wait()
    assert any(
        f"{os.sep}scipy{os.sep}" in open(f"/proc/{drawer.process.pid}/maps").read() for drawer in drawing._drawers
    )


@needs_two_cores
def test_an_error_of_a_figure_is_raised_by_wait(tmp_path):
    bad = jobs(tmp_path)
    bad[1] = (
        "bode_figure",
        (lag(1.0, 1.0, "full"), lag(1.0, 1.0, "deduced"), "u", "nothing", 10.0, tmp_path / "b.png"),
        {},
    )
    with pytest.raises(UserError, match="no output 'nothing'"):
        drawing.start(bad).wait()
    assert (tmp_path / "bode.png").is_file()  # the other figure was still drawn
    assert drawing._idle.qsize() == len(drawing._drawers)  # and no drawer was lost


@needs_two_cores
def test_a_figure_that_cannot_be_written_is_its_error_not_a_dead_drawer(tmp_path):
    # A full disk or a missing folder raises OSError in the drawer: raised
    # here as the figure's error, not taken for the drawer's death (which
    # would draw it again here, and replace a drawer that is well).
    drawing.start(jobs(tmp_path)).wait()  # the drawers are up
    before = [drawer.process.pid for drawer in drawing._drawers]
    (tmp_path / "a file").write_text("not a folder")
    with pytest.raises(OSError):
        drawing.start(jobs(tmp_path / "a file")).wait()
    assert [drawer.process.pid for drawer in drawing._drawers] == before
    assert all(drawer.process.poll() is None for drawer in drawing._drawers)


@needs_two_cores
def test_drawers_killed_between_bundles_are_replaced(tmp_path):
    drawing.prestart()
    killed = {drawer.process.pid for drawer in drawing._drawers}
    for drawer in list(drawing._drawers):
        drawer.process.kill()
        drawer.process.wait()
    written = drawing.start(jobs(tmp_path)).wait()
    assert all(path.is_file() for path in written)
    # New drawers drew them (a dead one is replaced when it is given a figure).
    alive = {drawer.process.pid for drawer in drawing._drawers if drawer.process.poll() is None}
    assert len(alive) >= len(written) and not alive & killed


@needs_two_cores
def test_a_figure_whose_drawer_dies_is_drawn_here(tmp_path):
    (tmp_path / "first").mkdir()
    drawing.start(jobs(tmp_path / "first")).wait()  # the drawers are up
    started = drawing.start(jobs(tmp_path))
    for drawer in list(drawing._drawers):  # while they draw (or before: either way they are gone)
        drawer.process.kill()
    written = started.wait()
    assert all(path.is_file() for path in written)
    for name in ("bode.png", "pole_zero.png"):
        assert (tmp_path / name).read_bytes() == (tmp_path / "first" / name).read_bytes()


@needs_two_cores
def test_drawers_ignore_ctrl_c_and_end_with_their_parent(tmp_path):
    # A parent that starts its drawers, then is killed: they end by themselves.
    # They are in a session of their own: a Ctrl-C at the terminal does not
    # reach them; one sent to them directly is ignored.
    parent = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import time; from fmu_moda.bundle import drawing; "
            "drawing.prestart(); print(*[d.process.pid for d in drawing._drawers], flush=True); "
            "time.sleep(60)",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    pids = [int(word) for word in parent.stdout.readline().split()]
    # One session, not the parent's: the first drawer leads it, the others are forked from it.
    assert len(pids) == drawing.drawers_wanted() and all(os.getsid(pid) == pids[0] != os.getsid(0) for pid in pids)
    deadline = time.monotonic() + 60
    while not all(_ignores_sigint(pid) for pid in pids) and time.monotonic() < deadline:
        time.sleep(0.05)  # until they have started and set SIGINT aside
    for pid in pids:
        os.kill(pid, signal.SIGINT)
    time.sleep(0.5)
    assert all(_alive(pid) for pid in pids)  # Ctrl-C is the parent's to handle
    parent.kill()
    parent.wait()
    deadline = time.monotonic() + 30
    while any(_alive(pid) for pid in pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(_alive(pid) for pid in pids)


def _ignores_sigint(pid: int) -> bool:
    with open(f"/proc/{pid}/status") as status:
        ignored = next(line for line in status if line.startswith("SigIgn:")).split()[1]
    return bool(int(ignored, 16) & (1 << (signal.SIGINT - 1)))


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_one_core_draws_here(tmp_path, monkeypatch):
    monkeypatch.setattr(drawing, "drawers_wanted", lambda: 0)
    monkeypatch.setattr(drawing, "_idle", None)
    monkeypatch.setattr(drawing, "_drawers", [])
    written = drawing.start(jobs(tmp_path)).wait()
    assert all(path.is_file() for path in written)
    assert drawing._drawers == []


def test_no_figure_or_one_starts_no_drawer(tmp_path, monkeypatch):
    # --no-figures must not pay for drawers starting (nor wait for them at exit).
    monkeypatch.setattr(drawing, "_idle", None)
    monkeypatch.setattr(drawing, "_drawers", [])
    assert drawing.start([]).wait() == []
    assert drawing.start(jobs(tmp_path)[:1]).wait() == [tmp_path / "bode.png"]
    assert drawing._drawers == [] and drawing._idle is None


@needs_two_cores
def test_a_figure_failing_in_a_drawer_leaves_no_bundle_and_no_partial(project, tmp_path, monkeypatch):
    # The real path: figures drawn by child processes. One of them fails (a
    # pair the models lack); write_bundle raises it, after every figure has
    # ended, and neither the bundle nor a temporary folder is left.
    from fmu_moda.bundle import writer as bundle
    from fmu_moda.bundle.report import Gates
    from fmu_moda.pipeline.deduction import deduce_workflow

    deduction = deduce_workflow(project / "workflows" / "quarter_car_tire_deflection.yaml", progress=lambda line: None)
    real = bundle._figure_jobs

    def with_a_bad_one(deduction, folder, pairs):
        jobs, files = real(deduction, folder, pairs)
        full = deduction.full_model
        return jobs + [
            (
                "pole_zero_figure",
                (full, deduction.model, full.inputs[0], "no_such_output", folder / "figures" / "bad.png"),
                {},
            )
        ], files

    monkeypatch.setattr(bundle, "_figure_jobs", with_a_bad_one)
    monkeypatch.setattr(bundle.figure_cache, "restore", lambda key, path: False)  # all drawn, none copied
    with pytest.raises(UserError, match="no output 'no_such_output'"):
        bundle.write_bundle(deduction, tmp_path / "out", Gates(), progress=lambda line: None)
    assert list(tmp_path.iterdir()) == []
    assert drawing._drawers  # drawn by child processes


def test_drawers_collect_garbage_only_between_figures(tmp_path):
    # In a fresh interpreter, as the drawers' first process is: after the
    # preparation the collector is off and the import frozen; a figure's
    # cycles stay until the collection between figures frees them.
    script = f"""
import gc
from matplotlib.figure import Figure
from fmu_moda.bundle import drawing
from fmu_moda.bundle.bode import bode_figure
from fmu_moda.moda.linear_model import LinearModel
drawing._prepare_drawers()
assert not gc.isenabled() and gc.get_freeze_count() > 1000
model = LinearModel([[-1.0]], [[1.0]], [[1.0]], [[0.0]], ["x"], ["u"], ["y"])
bode_figure(model, model, "u", "y", 10.0, {str(tmp_path / "bode.png")!r})
count = lambda: sum(isinstance(o, Figure) for o in gc.get_objects())
left = count()
drawing._collect_between_figures()
print(left, count(), gc.isenabled())
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["1", "0", "False"]


@needs_two_cores
def test_kill_all_ends_every_drawer_at_once(tmp_path):
    # The signal handler's first step: no drawer may still write a figure
    # into the staging folder it removes next.
    drawing.prestart()
    drawers = list(drawing._drawers)
    assert drawers and all(drawer.process.poll() is None for drawer in drawers)
    drawing.kill_all()
    deadline = time.monotonic() + 10
    while any(drawer.process.poll() is None for drawer in drawers) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert all(drawer.process.poll() is not None for drawer in drawers)
    written = drawing.start(jobs(tmp_path)).wait()  # and new ones start when figures are asked for
    assert all(path.is_file() for path in written)
