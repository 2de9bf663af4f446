"""The CAN bandwidth budget (issue 15): which channel sets reach the model's 10 kHz on classic CAN at 500 k /
1 Mbit/s and on CAN FD at 1 / 2 / 8 Mbit/s data rate, at what bus load — from the frames' bit counts (11-bit ids)
and the DBC's samples per block. A computation, not a measurement: run ``python bench/can_budget.py``.

Bit counts. Classic data frame of n bytes: 47 + 8n bits, of which the 34 + 8n from SOF to the CRC are stuffed;
worst case one stuff bit per 4 bits after the first, ⌊(34 + 8n − 1)/4⌋ (Davis et al. 2007): 111 bits for 8 bytes
without stuffing, 135 in the worst case. CAN FD frame with bit-rate switch: at the nominal rate SOF, 11-bit id, RRS,
IDE, FDF, res, BRS (17 bits) and CRC delimiter, ACK, ACK delimiter, EOF, IFS (13); at the data rate ESI, DLC, the
data, the stuff count (4), CRC-21 and its 7 fixed stuff bits; dynamic stuffing from SOF to the data's end, worst
case ⌊(bits − 1)/4⌋, split between the phases by their bits. Meter, status and verdict frames (≈ 4 classic
frames × 10 Hz ≈ 5 kbit/s worst case) are left out: under 1 % of 500 kbit/s.
"""

from __future__ import annotations

import math

from monitor.ingest.codec import block_layouts

RATE_HZ = 10000.0
SETS = (("phase a", 1), ("three currents", 3), ("six channels", 6))


def classic_bits(n_bytes: int, worst: bool) -> int:
    stuffed = 34 + 8 * n_bytes
    return 47 + 8 * n_bytes + ((stuffed - 1) // 4 if worst else 0)


def fd_bits(n_bytes: int, worst: bool) -> tuple[int, int]:
    """(nominal-rate bits, data-rate bits) of an FD frame with bit-rate switch."""
    nominal, data = 17 + 13, 1 + 4 + 8 * n_bytes + 4 + 21 + 7
    if worst:
        stuffed_nominal, stuffed_data = 17, 1 + 4 + 8 * n_bytes
        total = (stuffed_nominal + stuffed_data - 1) // 4
        at_nominal = math.floor(total * stuffed_nominal / (stuffed_nominal + stuffed_data))
        nominal, data = nominal + at_nominal, data + total - at_nominal
    return nominal, data


def main() -> None:
    layouts = block_layouts()
    classic, fd = layouts["EPG_WaveCurrent"], layouts["EPG_WaveCurrentFD"]
    print(f"classic block: {classic.samples} samples in {classic.length} bytes, {classic_bits(classic.length, False)}"
          f" bits ({classic_bits(classic.length, True)} worst case); FD block: {fd.samples} samples in {fd.length} "
          f"bytes, {sum(fd_bits(fd.length, False))} bits (%d nominal + %d data, worst case)" % fd_bits(fd.length, True))
    print("| bus | per channel at 10 kHz | " + " | ".join(name for name, _ in SETS) + " |")
    print("|---|---|" + "---|" * len(SETS))
    for nominal in (500e3, 1e6):
        frames = RATE_HZ / classic.samples
        load = [frames * classic_bits(classic.length, w) / nominal for w in (False, True)]
        print(_row(f"classic {nominal / 1e6:g} Mbit/s", frames, load))
    for nominal in (500e3, 1e6):
        for data in (1e6, 2e6, 8e6):
            if data < nominal:
                continue
            frames = RATE_HZ / fd.samples
            load = [frames * (b[0] / nominal + b[1] / data) for b in (fd_bits(fd.length, w) for w in (False, True))]
            print(_row(f"FD {nominal / 1e6:g} M nominal / {data / 1e6:g} M data", frames, load))


def _row(bus: str, frames: float, load: list[float]) -> str:
    cells = []
    for _, k in SETS:
        lo, hi = k * load[0], k * load[1]
        verdict = "fits" if hi <= 0.8 else "tight" if hi <= 1.0 else "no"
        cells.append(f"{100 * lo:.0f}–{100 * hi:.0f} % ({verdict})")
    return (f"| {bus} | {frames:.0f} frames/s, {100 * load[0]:.1f}–{100 * load[1]:.1f} % | " + " | ".join(cells)
            + " |")


if __name__ == "__main__":
    main()
