"""Sample CAN logs (regenerate with ``python -m monitor.ingest.samples``).

``fd6.blf``, two assets on CAN FD with the six channels (node 1 chaotic, node 2 period 2), and ``classic.blf``,
one asset on classic CAN with phase a alone (node 3, quasi-periodic), are simulated windows framed directly
(``samples.json`` says how). ``ramp-current.blf``, ``wear-drift.blf`` and ``hot-gear.blf`` are the shipped
scenarios as the virtual sensor sends them and ``epg record`` writes them (CAN FD, phase a, node 1, 70 dB), each
with the ground-truth timeline the sensor wrote (``NAME.truth.json``), for ``epg replay LOG --truth
NAME.truth.json``."""

from pathlib import Path

SAMPLES = Path(__file__).parent
LOGS = (SAMPLES / "fd6.blf", SAMPLES / "classic.blf")
SCENARIO_LOGS = {name: (SAMPLES / f"{name}.blf", SAMPLES / f"{name}.truth.json")
                 for name in ("ramp-current", "wear-drift", "hot-gear")}
