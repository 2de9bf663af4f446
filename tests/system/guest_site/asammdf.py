"""asammdf left out of the vcan guest's Python (first on its PYTHONPATH): python-can imports it, for its optional MF4
support, whenever it is installed (here by the dev extra), and with it sympy and more: 8.8 s of a 9.4 s
``import can`` on this host, 193 s in the guest under emulation. The monitor reads no MF4 log."""

raise ImportError("asammdf is left out of the vcan guest (tests/system/guest_site)")
