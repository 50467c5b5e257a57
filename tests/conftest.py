"""Shared fixtures: the example FMUs, built from the Modelica sources once per
test session in a temporary copy of ``fmus/`` (nothing is built in the tree)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from fmu_moda.modelica import export_fmu, library

REPOSITORY = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def example_library(tmp_path_factory) -> Path:
    """A built copy of ``fmus/``: ``<folder>/quarter_car/TireR1.fmu`` and so on."""
    folder = tmp_path_factory.mktemp("fmus")
    shutil.copytree(REPOSITORY / "fmus", folder, dirs_exist_ok=True,
                    ignore=shutil.ignore_patterns("*.fmu", library.STAMP_FILE))
    library.build_folder(folder, progress=lambda line: None)
    return folder


@pytest.fixture(scope="session")
def project(example_library, tmp_path_factory) -> Path:
    """The repository's layout with built FMUs: ``fmus/`` beside ``workflows/``,
    and a linearisation cache of its own."""
    from fmu_moda.fmu import cache

    root = tmp_path_factory.mktemp("project")
    shutil.copytree(example_library, root / "fmus")
    shutil.copytree(REPOSITORY / "workflows", root / "workflows")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv(cache.ENVIRONMENT_VARIABLE, str(root / "cache"))
        cache.clear_memory()
        yield root
    cache.clear_memory()


@pytest.fixture(scope="session")
def example_fmus(example_library) -> dict[str, Path]:
    """Every example FMU by model name (FMI 2.0)."""
    return {fmu.stem: fmu for fmu in sorted(example_library.rglob("*.fmu"))}


@pytest.fixture(scope="session")
def example_fmus_fmi3(tmp_path_factory) -> dict[str, Path]:
    """The example models exported as FMI 3.0."""
    folder = tmp_path_factory.mktemp("fmus3")
    built = {}
    for entry in library.entries(REPOSITORY / "fmus"):
        built[entry.model] = export_fmu(entry.source, entry.model, folder / f"{entry.model}.fmu", "3.0").path
    return built
