"""The project's Modelica → FMU exporter (rumoca front end, sympy, C template, gcc).

It exists because the example component variants must be FMUs and no Modelica
tool can be installed here; the pipeline itself accepts FMUs from any tool.
"""

from .export import ExportedFMU, export_fmu

__all__ = ["ExportedFMU", "export_fmu"]
