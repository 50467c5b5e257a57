"""Shared fixtures: the example FMUs, built from the Modelica sources once per
test session in a temporary copy of ``fmus/`` (nothing is built in the tree).

Under pytest-xdist the workers of one session share that build: the first
builds it under a lock in the session's common temporary folder, the others
wait and reuse it (they only read it)."""

from __future__ import annotations

import contextlib
import shutil
from pathlib import Path

import pytest

from fmu_moda import cache_folder
from fmu_moda.modelica import library

REPOSITORY = Path(__file__).resolve().parents[1]


def _built_once(request, tmp_path_factory, name: str, build) -> Path:
    """``build(folder)`` once per session, shared by the xdist workers."""
    if not hasattr(request.config, "workerinput"):  # no xdist: a folder of its own
        folder = tmp_path_factory.mktemp(name)
        build(folder)
        return folder
    import fcntl

    shared = tmp_path_factory.getbasetemp().parent  # common to this session's workers
    folder, done = shared / name, shared / f"{name}.done"
    with open(shared / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not done.exists():
            with contextlib.suppress(FileNotFoundError):
                shutil.rmtree(folder)  # a build that failed half-way
            folder.mkdir()
            build(folder)
            done.touch()
    return folder


@pytest.fixture(scope="session")
def example_library(request, tmp_path_factory) -> Path:
    """A built copy of ``fmus/``: ``<folder>/quarter_car/TireR1.fmu`` and so on."""

    def build(folder: Path) -> None:
        shutil.copytree(
            REPOSITORY / "fmus", folder, dirs_exist_ok=True, ignore=shutil.ignore_patterns("*.fmu", library.STAMP_FILE)
        )
        library.build_folder(folder, progress=lambda line: None)

    return _built_once(request, tmp_path_factory, "fmus", build)


@pytest.fixture(scope="session")
def project(example_library, tmp_path_factory) -> Path:
    """The repository's layout with built FMUs: ``fmus/`` beside ``workflows/``,
    and a linearisation cache of its own."""
    from fmu_moda.fmu import cache

    root = tmp_path_factory.mktemp("project")
    shutil.copytree(example_library, root / "fmus")
    shutil.copytree(REPOSITORY / "workflows", root / "workflows")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv(cache_folder.ENVIRONMENT_VARIABLE, str(root / "cache"))
        cache.clear_memory()
        yield root
    cache.clear_memory()


@pytest.fixture(scope="session")
def example_fmus(example_library) -> dict[str, Path]:
    """Every example FMU by model name (FMI 2.0)."""
    return {fmu.stem: fmu for fmu in sorted(example_library.rglob("*.fmu"))}


@pytest.fixture(scope="session")
def example_fmus_fmi3(request, tmp_path_factory) -> dict[str, Path]:
    """The example models exported as FMI 3.0 (built in parallel, one job per core)."""

    def build(folder: Path) -> None:
        shutil.copytree(
            REPOSITORY / "fmus", folder, dirs_exist_ok=True, ignore=shutil.ignore_patterns("*.fmu", library.STAMP_FILE)
        )
        library.build_folder(folder, "3.0", progress=lambda line: None)

    folder = _built_once(request, tmp_path_factory, "fmus3", build)
    return {entry.model: entry.fmu for entry in library.entries(folder)}


@pytest.fixture()
def project_copy(project, tmp_path, monkeypatch):
    """The workflows and FMUs in a folder of this test, with a cache of its own
    (the cluster's workers inherit it)."""
    from fmu_moda.fmu import cache

    shutil.copytree(project / "workflows", tmp_path / "workflows")
    shutil.copytree(project / "fmus", tmp_path / "fmus")
    monkeypatch.setenv(cache_folder.ENVIRONMENT_VARIABLE, str(tmp_path / "cache"))
    cache.clear_memory()
    yield tmp_path
    cache.clear_memory()


@pytest.fixture()
def workflows(project, tmp_path):
    """A folder with the repository's workflows beside the built FMUs."""
    folder = tmp_path / "workflows"
    shutil.copytree(project / "workflows", folder)
    shutil.copytree(project / "fmus", tmp_path / "fmus")
    return folder


CHROMIUM_FLAGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
]


@pytest.fixture(scope="module")
def chromium():
    """Headless Chromium (Debian's package) driven by Playwright, for the pages' browser tests."""
    executable = shutil.which("chromium") or shutil.which("chromium-browser")
    if executable is None:
        pytest.fail(
            "the browser test needs Chromium: install Debian's package (apt-get install chromium); "
            ".ci/run installs it when missing"
        )
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=executable, args=CHROMIUM_FLAGS)
        yield browser
        browser.close()
