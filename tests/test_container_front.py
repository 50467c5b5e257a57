"""Tests of the container's front library (``fmu_moda.bundle.container_front``).

Oracle: the toolbox's runtime itself. The same container is simulated by
fmpy with its front and without it (the runtime put back under the model
identifier, as the toolbox ships it): the front must leave out exactly the
runtime's notices, and pass on everything else with its status, in order.
"""

import re
import shutil
import zipfile
from pathlib import Path

import fmpy
import pytest

from fmu_moda.bundle import container_front
from fmu_moda.bundle.container import build_container
from fmu_moda.bundle.container_front import NOTICES

from test_ssp import quarter_car_system

pytest.importorskip("fmu_manipulation_toolbox", reason="fmu-manipulation-toolbox (a test dependency) is not installed")

pytestmark = pytest.mark.skipif(not container_front.available(), reason="the front needs the POSIX dynamic loader")

STEP = 1e-3
VERSION, SOLVER, SEQUENTIAL, MONO_THREAD, MULTI_THREAD = NOTICES


class Log:
    """An fmpy logger that keeps every message, as (status, category, message)."""

    def __init__(self):
        self.messages = []

    def __call__(self, component_environment, instance_name, status, category, message):
        # The folder fmpy unzips the FMU into differs from run to run.
        text = re.sub(r"/tmp\w+/", "<unzipped>/", message.decode())
        self.messages.append((status, category.decode(), text))

    @property
    def above_info(self):
        return [(status, message) for status, _, message in self.messages if status != 0]


def library_entry(path):
    identifier = fmpy.read_model_description(str(path)).coSimulation.modelIdentifier
    return f"binaries/{fmpy.platform}/{identifier}{fmpy.sharedLibraryExtension}"


def runtime_entry():
    return f"binaries/{fmpy.platform}/{container_front.runtime_name()}"


def rewritten(path, target, change):
    """A copy of the FMU at ``path`` with its files changed by ``change(files)``."""
    with zipfile.ZipFile(path) as source:
        files = {info.filename: source.read(info) for info in source.infolist()}
    change(files)
    Path(target).parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(target, "w") as copy:
        for name, data in files.items():
            copy.writestr(name, data)
    return Path(target)


def without_front(path, target):
    """The container as the toolbox ships it: its runtime under the model identifier."""

    def put_back(files):
        files[library_entry(path)] = files.pop(runtime_entry())

    return rewritten(path, target, put_back)


def run(path, debug_logging=False):
    log = Log()
    fmpy.simulate_fmu(str(path), stop_time=0.01, output_interval=STEP, logger=log, debug_logging=debug_logging)
    return log


@pytest.fixture(scope="module")
def car(example_fmus, tmp_path_factory):
    folder = tmp_path_factory.mktemp("front")
    return build_container(quarter_car_system(example_fmus, (1, 1, 1, 1, 1)), folder / "Car.fmu", STEP).path


def test_the_library_is_the_front_and_the_runtime_is_the_toolboxs(car):
    import fmu_manipulation_toolbox

    shipped = Path(fmu_manipulation_toolbox.__file__).parent / "resources" / "linux64" / "container.so"
    with zipfile.ZipFile(car) as fmu:
        library, runtime = fmu.read(library_entry(car)), fmu.read(runtime_entry())
    assert library == container_front.front_library()
    if fmpy.platform == "linux64":
        assert runtime == shipped.read_bytes()


def test_the_runtime_alone_logs_its_notices_and_the_front_none(car, tmp_path):
    raw = run(without_front(car, tmp_path / "raw.fmu"))
    assert raw.above_info == [VERSION, SOLVER, MONO_THREAD]
    assert run(car).messages == []  # nothing else is logged without debug logging


def test_with_debug_logging_the_front_passes_on_everything_the_notices_as_ok(car, tmp_path):
    raw = run(without_front(car, tmp_path / "raw.fmu"), debug_logging=True)
    fronted = run(car, debug_logging=True)
    notices = {message for _, message in NOTICES}
    expected = [(0 if message in notices else status, category, message) for status, category, message in raw.messages]
    assert len(raw.messages) > 10  # the runtime's reading of its configuration, line by line
    assert fronted.messages == expected
    # Two of them come before the runtime reads its configuration: no container avoids them.
    said = [message for _, _, message in fronted.messages]
    assert said.index(VERSION[1]) < said.index(SOLVER[1]) < said.index("Reading 'container.txt'...")


@pytest.mark.parametrize(
    ("schedule", "notice"), [({"sequential": True}, SEQUENTIAL), ({"mt": True}, MULTI_THREAD)], ids=["seq", "mt"]
)
def test_every_schedules_notice_is_left_out(example_fmus, tmp_path, monkeypatch, schedule, notice):
    from fmu_manipulation_toolbox.container import FMUContainer

    make_fmu = FMUContainer.make_fmu
    monkeypatch.setattr(FMUContainer, "make_fmu", lambda self, *args, **kw: make_fmu(self, *args, **kw, **schedule))
    built = build_container(quarter_car_system(example_fmus, (1, 1, 1, 1, 1)), tmp_path / "Car.fmu", STEP).path
    assert run(without_front(built, tmp_path / "raw.fmu")).above_info == [VERSION, SOLVER, notice]
    assert run(built).above_info == []


def test_an_error_of_the_runtime_is_passed_on_with_its_status(car, tmp_path):
    # A container without its configuration: the runtime's own error, not a notice.
    def no_configuration(files):
        del files["resources/container.txt"]

    broken = rewritten(car, tmp_path / "broken" / "Car.fmu", no_configuration)
    logs = []
    for path in (without_front(broken, tmp_path / "raw" / "Car.fmu"), broken):
        log = Log()
        with pytest.raises(Exception, match="instantiate"):
            fmpy.simulate_fmu(str(path), stop_time=0.01, output_interval=STEP, logger=log)
        logs.append(log)
    raw, fronted = logs
    errors = [(status, message) for status, message in raw.above_info if (status, message) not in NOTICES]
    assert errors and all(status >= 3 for status, _ in errors)
    assert fronted.above_info == errors


def test_a_missing_runtime_is_said_in_the_log(car, tmp_path):
    def no_runtime(files):
        del files[runtime_entry()]

    log = Log()
    with pytest.raises(Exception, match="instantiate"):
        fmpy.simulate_fmu(str(rewritten(car, tmp_path / "Car.fmu", no_runtime)), stop_time=0.01, logger=log)
    [(status, message)] = log.above_info
    assert status == 3 and re.match(r"cannot load .*/container-runtime\.so: ", message), message


def test_the_notices_are_the_same_in_c_and_in_python():
    source = (Path(container_front.__file__).parent / "c" / container_front.SOURCE).read_text()
    table = source[source.index("NOTICES[] = {") : source.index("};", source.index("NOTICES[] = {"))]
    status = {"fmi2Warning": 1, "fmi2Error": 3}
    found = [(status[s], m) for s, m in re.findall(r'\{(fmi2\w+), "((?:[^"\\]|\\.)*)"\}', table)]
    assert found == list(NOTICES)


def test_the_front_is_compiled_once_per_cache_folder(tmp_path, monkeypatch):
    from fmu_moda import cache_folder

    compiled = []
    compile_front = container_front._compile

    def counted(log):
        compiled.append(log)
        return compile_front(log)

    monkeypatch.setattr(container_front, "_compile", counted)
    monkeypatch.setattr(container_front, "_fronts", {})
    monkeypatch.setenv(cache_folder.ENVIRONMENT_VARIABLE, str(tmp_path / "cache"))
    first = container_front.front_library(progress=lambda line: None)
    monkeypatch.setattr(container_front, "_fronts", {})  # another process: the cache folder's entry
    assert container_front.front_library(progress=lambda line: None) == first and len(compiled) == 1
    [entry] = (tmp_path / "cache" / container_front.CACHE_FOLDER).glob(f"*{fmpy.sharedLibraryExtension}")
    damaged = first[:-1] + bytes([first[-1] ^ 1])
    entry.write_bytes(damaged)  # compiled again
    monkeypatch.setattr(container_front, "_fronts", {})
    assert container_front.front_library(progress=lambda line: None) != damaged and len(compiled) == 2
    shutil.rmtree(tmp_path / "cache")
