"""Print the lowest allowed version of every direct dependency in pyproject.toml as pip pins.

`>=X` and `==X` become `==X` (extras kept); a dependency without a lower bound is an error, because an
open floor is exactly what this job exists to test. Used by .ci/lowest.
"""

import re
import sys
import tomllib
from pathlib import Path

project = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())["project"]
deps = list(project["dependencies"]) + list(project["optional-dependencies"]["dev"])
pins = {}
for dep in deps:
    m = re.match(r"^([A-Za-z0-9_.-]+)(\[[^\]]*\])?\s*(.*)$", dep)
    name, extras, spec = m.group(1), m.group(2) or "", m.group(3)
    low = re.search(r"(?:>=|==)\s*([0-9][^,;\s]*)", spec)
    if not low:
        sys.exit(f"{dep!r} has no lower bound in pyproject.toml")
    pins[name.lower()] = f"{name}{extras}=={low.group(1)}"
print("\n".join(sorted(pins.values())))
