"""fmu-moda: deduce proper input-output models of FMU component systems (IO-MODA)."""

__version__ = "0.1.0"
