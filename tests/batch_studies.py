"""Studies for the batch tests: a grid over one stiffness, and how to write a study file."""

from pathlib import Path

GRID = """study: suspension stiffness
workflow: quarter_car_tire_deflection.yaml
vary:
  Suspension.k_s: [8000, 15555, 32000]
"""


def study_file(folder: Path, text: str, name: str = "study.yaml") -> Path:
    path = folder / "workflows" / name
    path.write_text(text)
    return path
