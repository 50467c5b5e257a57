"""Tests of the figures drawn once for the same content (fmu_moda.bundle.figure_cache).

The oracle of a figure copied from the cache is the same figure drawn: the
PNG bytes are equal (a figure depends only on what it is given and the code
that draws it, in matplotlib's default style; test_drawing.py).
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from fmu_moda import cache_folder
from fmu_moda.bundle import drawing, figure_cache
from fmu_moda.moda.linear_model import LinearModel

PACKAGE = Path(figure_cache.__file__).resolve().parents[1]


@pytest.fixture(autouse=True)
def cache(tmp_path, monkeypatch):
    """A cache folder of this test's own."""
    monkeypatch.setenv(cache_folder.ENVIRONMENT_VARIABLE, str(tmp_path / "cache"))
    return tmp_path / "cache"


def lag(gain, pole, name):
    return LinearModel([[-pole]], [[1.0]], [[gain]], [[0.0]], ["x"], ["u"], ["y"], name=name)


def jobs(folder, gain=2.0):
    full, deduced = lag(1.0, 1.0, "full"), lag(gain, 2.0, "deduced")
    return [
        ("bode_figure", (full, deduced, "u", "y", 10.0, folder / "bode.png"), {}),
        ("pole_zero_figure", (full, deduced, "u", "y", folder / "pole_zero.png"), {"froi": 10.0}),
    ]


def draw(figures, folder, monkeypatch, **options):
    """Draw ``jobs(folder)`` through ``figures``; the jobs the drawers were given."""
    folder.mkdir()
    given = []
    real = drawing.start

    def start(asked):
        given.extend(asked)
        return real(asked)

    monkeypatch.setattr(drawing, "start", start)
    figures.start(jobs(folder, **options)).wait()
    figures.keep_drawn()
    monkeypatch.setattr(drawing, "start", real)
    return [job[0] for job in given]


def test_a_figure_drawn_once_is_copied_the_next_time_byte_for_byte(tmp_path, monkeypatch):
    first, second = figure_cache.Figures(), figure_cache.Figures()
    assert draw(first, tmp_path / "first", monkeypatch) == ["bode_figure", "pole_zero_figure"]
    assert draw(second, tmp_path / "second", monkeypatch) == []  # nothing drawn
    assert first.keys == second.keys and len(set(first.keys)) == 2
    for name in ("bode.png", "pole_zero.png"):
        assert (tmp_path / "second" / name).read_bytes() == (tmp_path / "first" / name).read_bytes()
    # Other models: other figures, drawn.
    drawn = draw(figure_cache.Figures(), tmp_path / "other", monkeypatch, gain=3.0)
    assert drawn == ["bode_figure", "pole_zero_figure"]
    assert (tmp_path / "other" / "bode.png").read_bytes() != (tmp_path / "first" / "bode.png").read_bytes()


def test_the_key_is_the_request_without_its_path(tmp_path):
    (bode, pole_zero), elsewhere = jobs(tmp_path), jobs(tmp_path / "elsewhere")
    assert figure_cache.key(bode, bode[1][-1]) == figure_cache.key(elsewhere[0], elsewhere[0][1][-1])
    keys = {
        figure_cache.key(bode, bode[1][-1]),
        figure_cache.key(pole_zero, pole_zero[1][-1]),
        figure_cache.key(jobs(tmp_path, gain=2.5)[0], tmp_path / "bode.png"),
        figure_cache.key((bode[0], bode[1], {"metric": "magnitude"}), bode[1][-1]),
        figure_cache.key((bode[0], bode[1][:4] + (20.0, bode[1][5]), {}), bode[1][-1]),
    }
    assert len(keys) == 5


def test_the_key_is_the_same_in_another_process(tmp_path):
    # Python randomises the hash of strings per process; a key must not
    # depend on it, or no warm run would find its figures.
    script = f"""
from pathlib import Path
import sys
sys.path.insert(0, {str(Path(__file__).parent)!r})
from test_figure_cache import jobs
from fmu_moda.bundle import figure_cache
job = jobs(Path({str(tmp_path)!r}))[1]
print(figure_cache.key(job, job[1][-1]))
"""
    keys = {
        subprocess.run(
            [sys.executable, "-c", script], env={**os.environ, "PYTHONHASHSEED": seed}, capture_output=True, text=True
        ).stdout.strip()
        for seed in ("1", "2")
    }
    job = jobs(tmp_path)[1]
    assert keys == {figure_cache.key(job, job[1][-1])}


def test_a_changed_entry_is_drawn_again(tmp_path, monkeypatch, cache):
    draw(figure_cache.Figures(), tmp_path / "first", monkeypatch)
    entry = next((cache / figure_cache.FOLDER).glob("*.png"))
    entry.write_bytes(entry.read_bytes()[:-1] + b"\0")  # no longer what its signed record says
    assert draw(figure_cache.Figures(), tmp_path / "second", monkeypatch) != []
    for name in ("bode.png", "pole_zero.png"):
        assert (tmp_path / "second" / name).read_bytes() == (tmp_path / "first" / name).read_bytes()


def test_the_cache_forgets_the_least_recently_used_beyond_its_size(tmp_path, monkeypatch, cache):
    monkeypatch.setattr(figure_cache, "MAX_ENTRIES", 3)
    first = figure_cache.Figures()
    draw(first, tmp_path / "a", monkeypatch)
    os.utime(cache / figure_cache.FOLDER / f"{first.keys[0]}.png", ns=(1, 1))  # the Bode figure: the oldest
    draw(figure_cache.Figures(), tmp_path / "b", monkeypatch, gain=3.0)  # two more: one too many
    kept = sorted(path.name for path in (cache / figure_cache.FOLDER).iterdir())
    assert len([name for name in kept if name.endswith(".png")]) == 3
    assert f"{first.keys[0]}.png" not in kept and f"{first.keys[0]}.png.json" not in kept
    assert f"{first.keys[1]}.png" in kept


def test_a_cache_folder_that_cannot_be_written_keeps_nothing_and_fails_nothing(tmp_path, monkeypatch):
    blocked = tmp_path / "a file"
    blocked.write_text("not a folder")
    monkeypatch.setenv(cache_folder.ENVIRONMENT_VARIABLE, str(blocked))
    assert draw(figure_cache.Figures(), tmp_path / "first", monkeypatch) == ["bode_figure", "pole_zero_figure"]
    assert draw(figure_cache.Figures(), tmp_path / "second", monkeypatch) == ["bode_figure", "pole_zero_figure"]
    figure_cache.remember(tmp_path / "first" / "bode.png", ["0" * 64])
    assert not figure_cache.drawn_before([tmp_path / "first" / "bode.png"])


def test_drawn_before_says_whether_a_workflows_last_figures_are_all_kept(tmp_path, monkeypatch, cache):
    workflow = tmp_path / "w.yaml"
    workflow.write_text("system: s\n")
    assert not figure_cache.drawn_before([workflow])  # never deduced
    figures = figure_cache.Figures()
    draw(figures, tmp_path / "first", monkeypatch)
    figure_cache.remember(workflow, figures.keys)
    assert figure_cache.drawn_before([workflow])
    assert not figure_cache.drawn_before([workflow, tmp_path / "missing.yaml"])
    workflow.write_text("system: t\n")  # another workflow now
    assert not figure_cache.drawn_before([workflow])
    workflow.write_text("system: s\n")
    (cache / figure_cache.FOLDER / f"{figures.keys[0]}.png").unlink()  # a figure no longer kept
    assert not figure_cache.drawn_before([workflow])
    figure_cache.remember(workflow, ["../../provenance.key"])  # a record that names no figure
    assert not figure_cache.drawn_before([workflow])


def test_the_key_covers_every_module_of_fmu_moda_a_drawer_loads(tmp_path):
    # A change to any of them may change a figure: each is in SOURCES, whose
    # content is part of every key. The drawer draws every kind of figure.
    script = f"""
import sys
from pathlib import Path
from fmu_moda.bundle import drawing
from fmu_moda.moda.frequency_response import pairs
from fmu_moda.moda.linear_model import LinearModel
drawing._prepare_drawers()
full = LinearModel([[-1.0]], [[1.0]], [[1.0]], [[0.0]], ["x"], ["u"], ["y"], name="full")
deduced = LinearModel([[-2.0]], [[1.0]], [[2.0]], [[0.0]], ["x"], ["u"], ["y"], name="deduced")
pair = tuple(system.with_roots() for system in pairs(full, deduced)["u", "y"])
folder = Path({str(tmp_path)!r})
trace = {{"criteria": {{"froi": 10.0}}, "options": {{"co_check": True}}, "epsilon_window": None,
          "alpha_window": None, "trace": [{{"stage": 1, "iteration": 1, "baseline": {{"a": 0}},
          "candidates": [{{"component": "a", "ranks": {{"a": 1}}, "passed": True, "chosen": True, "rho": 3.0}}]}}]}}
search = {{"target": 0.1, "chosen": 0, "metric": "complex",
           "rows": [{{"epsilon": [0.01, 1.0], "system_rank": 1, "frf_error": 0.05}}]}}
for job in [
    ("bode_figure", (full, deduced, "u", "y", 10.0, folder / "b.png"), {{"pair": pair}}),
    ("pole_zero_figure", (full, deduced, "u", "y", folder / "p.png"), {{"froi": 10.0, "pair": pair}}),
    ("progression_figure", (trace, ["a"], folder / "s.png"), {{}}),
    ("epsilon_figure", (search, 0.1, folder / "e.png"), {{}}),
]:
    drawing._call(job)
for name, module in sys.modules.items():
    if name.startswith("fmu_moda") and getattr(module, "__file__", None):
        print(module.__file__)
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    loaded = {Path(line).resolve().relative_to(PACKAGE).as_posix() for line in done.stdout.split()}
    assert "bundle/figures.py" in loaded and "moda/frequency_response.py" in loaded
    assert loaded <= set(figure_cache.SOURCES), loaded - set(figure_cache.SOURCES)
    assert all((PACKAGE / name).is_file() for name in figure_cache.SOURCES)


def test_a_device_or_a_pipe_given_as_a_workflow_is_not_read(tmp_path):
    # drawn_before runs before the workflow is checked: it must neither read
    # /dev/zero for ever nor wait for a writer of a pipe.
    pipe = tmp_path / "pipe.yaml"
    os.mkfifo(pipe)
    assert not figure_cache.drawn_before([Path("/dev/zero")])
    assert not figure_cache.drawn_before([pipe])
    figure_cache.remember(Path("/dev/zero"), [])
    assert not (Path(os.environ[cache_folder.ENVIRONMENT_VARIABLE]) / figure_cache.FOLDER).exists()
