"""The image's requirements, one per line on stdout: pyproject.toml's dependencies, with the libraries the shipped
model was trained with pinned to the versions its card records, so that the image unpickles and runs the model
with the code that made it (a newer scikit-learn or LightGBM may refuse the file or change its answers).

Run from the folder that holds pyproject.toml and the card (the image's build stage); standard library only.
"""

from __future__ import annotations

import json
import re
import sys
import tomllib
from pathlib import Path

CARD = Path("monitor/models/default.card.json")


def requirements(pyproject: dict, card: dict) -> list[str]:
    """The dependencies, each library the card pins (other than Python) as ``name[extras]==version`` in its place
    (a PEP 508 requirement starts with its name and extras; the rest, the version range, gives way to the pin)."""
    pins = {k.lower(): v for k, v in card["libraries"].items() if k != "python"}
    out = []
    for req in pyproject["project"]["dependencies"]:
        name, extras = re.match(r"([A-Za-z0-9._-]+)(\[[^\]]*\])?", req).groups()
        pin = pins.pop(name.lower(), None)
        out.append(req if pin is None else f"{name}{extras or ''}=={pin}")
    return out + [f"{name}=={version}" for name, version in sorted(pins.items())]


if __name__ == "__main__":
    with open("pyproject.toml", "rb") as f:
        project = tomllib.load(f)
    sys.stdout.write("\n".join(requirements(project, json.loads(CARD.read_text()))) + "\n")
