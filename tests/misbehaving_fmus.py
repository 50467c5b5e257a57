"""FMUs that misbehave as vendor code can: they hang, crash or exit inside an
FMI call. Each is an exported example FMU whose C runtime is patched and
which ships sources only, so that fmu-moda compiles it on first use.

The patched call first creates the file named by the environment variable
``FMU_MODA_TEST_MARKER`` (when set), so that a test knows the process is
inside vendor code before it acts.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

MARKER_VARIABLE = "FMU_MODA_TEST_MARKER"

#: What the patched call does after it has left the marker.
BEHAVIOURS = {
    "hang": "for (volatile int spin = 1; spin;) { }",
    "segfault": "*(volatile int *)0 = 1;",
    "abort": "abort();",
    "exit": "exit(3);",
}

#: The call patched in each runtime: the first one a linearisation makes
#: after initialisation.
_CALLS = {"sources/fmi2_runtime.c": "fmi2GetDerivatives(",
          "sources/fmi3_runtime.c": "fmi3GetContinuousStateDerivatives("}


def _patch(source: str, behaviour: str) -> str:
    function = next(call for call in _CALLS.values() if call in source)
    start = source.index("{", source.index(function)) + 1
    injected = ("\n    { const char *marker = getenv(\"" + MARKER_VARIABLE + "\");\n"
                "      if (marker) { FILE *file = fopen(marker, \"w\"); if (file) fclose(file); }\n"
                f"      {BEHAVIOURS[behaviour]} }}\n")
    return source[:start] + injected + source[start:]


def misbehaving(fmu: Path, target: Path, behaviour: str) -> Path:
    """Write ``target``: ``fmu`` without binaries, its runtime patched to
    ``behaviour`` (a key of :data:`BEHAVIOURS`)."""
    with zipfile.ZipFile(fmu) as old, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as new:
        for info in old.infolist():
            if info.filename.startswith("binaries/"):
                continue
            data = old.read(info)
            if info.filename in _CALLS:
                data = _patch(data.decode(), behaviour).encode()
            new.writestr(info.filename, data)
    return target
