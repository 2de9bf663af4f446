"""Sample CAN logs of simulated windows (regenerate with ``python -m monitor.ingest.samples``): ``fd6.blf``, two
assets on CAN FD with the six channels (node 1 chaotic, node 2 period 2), and ``classic.blf``, one asset on
classic CAN with phase a alone (node 3, quasi-periodic); ``samples.json`` says how they were made."""

from pathlib import Path

SAMPLES = Path(__file__).parent
LOGS = (SAMPLES / "fd6.blf", SAMPLES / "classic.blf")
