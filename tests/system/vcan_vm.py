"""A qemu guest with a real SocketCAN: Debian's generic kernel (this machine's has no CAN), booted under TCG with the
host's root shared read-only over virtio-9p and chrooted into, so the guest runs the host's Python, this repository
and can-utils at their host paths; one writable 9p share (the run folder) carries inputs, results and the exit code.

Build once (``python3 tests/system/vcan_vm.py build``; ``.ci/vcan-vm.sh`` runs it in the background while the tests
start): the kernel package ``linux-image-amd64`` depends on, fetched with ``apt-get download``, its ``vmlinuz``
decompressed to the ELF ``vmlinux`` that ``qemu -M microvm`` boots directly, and a busybox initramfs with the CAN,
traffic-shaping and 9p modules. The build holds a lock, so a test that needs the guest waits for a build in
progress instead of starting a second one; a stamp names what was built, so a changed module list rebuilds.

Facts of these machines (see /work/shared/recipes/vcan-vm): ``/dev/kvm`` cannot boot a stock kernel here (nested
PVM), hence ``-accel tcg``; about half the boots hang calibrating the TSC without ``tsc_early_khz``.
"""

from __future__ import annotations

import argparse
import fcntl
import gzip
import hashlib
import json
import lzma
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CACHE = Path(os.environ.get("EPG_VCAN_VM_CACHE", ROOT / ".cache" / "vcan-vm"))
#: Loaded in the guest with their dependencies (modprobe's order): CAN (vcan, raw sockets), traffic control to make
#: a slow link for some CAN ids (prio qdisc, token bucket, a filter on CAN ids: its full queue answers ENOBUFS) and
#: 9p over virtio-mmio (microvm's bus).
MODULES = ("vcan", "can-raw", "sch_prio", "sch_tbf", "cls_basic", "em_canid", "9pnet_virtio", "9p", "virtio_mmio")
#: numba compiles for the CPU it sees, and TCG's is not the host's: both sides compile for the generic x86-64, so
#: the cache the host warms is the one the guest reads.
NUMBA_PIN = {"NUMBA_CPU_NAME": "generic", "NUMBA_CPU_FEATURES": ""}
MEMORY_MB = 3072  # two Python processes with numpy, numba and the model

INIT = r"""#!/bin/busybox sh
# The guest's /init: modules, then the host root (read-only 9p) with tmpfs /run, /var/tmp, /dev/shm (not /tmp:
# a checkout or virtualenv under the host's /tmp must stay visible) and the writable run folder,
# chrooted into to run $SHARE/run.sh; its output and exit code go to the run folder, then power-off.
/bin/busybox --install -s /bin
export PATH=/bin
mount -t proc proc /proc; mount -t sysfs sys /sys; mount -t devtmpfs dev /dev
for m in $(cat /modules.order); do insmod /modules/$m.ko || echo "GUEST: insmod $m failed"; done
ip link set lo up
SHARE=; for a in $(cat /proc/cmdline); do case $a in epg.share=*) SHARE=${a#epg.share=};; esac; done
R=/newroot; mkdir -p $R
o=trans=virtio,version=9p2000.L,msize=512000
mount -t 9p -o $o,cache=loose,ro hostroot $R || echo "GUEST: 9p root mount failed"
mount -t proc proc $R/proc; mount -t sysfs sys $R/sys; mount -t devtmpfs dev $R/dev
for d in /run /var/tmp /dev/shm; do mkdir -p $R$d; mount -t tmpfs tmp $R$d; done
mkdir -p $R$SHARE 2>/dev/null; mount -t 9p -o $o share $R$SHARE || echo "GUEST: 9p share mount failed"
echo "GUEST: chroot at uptime $(cut -d' ' -f1 /proc/uptime) s"
chroot $R /usr/bin/env -i HOME=/var/tmp TMPDIR=/var/tmp PATH=/usr/sbin:/usr/bin:/sbin:/bin \
    /bin/bash $SHARE/run.sh > $R$SHARE/out.txt 2>&1
echo "rc=$?" > $R$SHARE/rc
sync; umount $R$SHARE
echo "GUEST: done at uptime $(cut -d' ' -f1 /proc/uptime) s"
poweroff -f
"""


class GuestUnavailable(RuntimeError):
    """The guest cannot be built or booted here (no qemu, no apt, a failed build): the reason, for a skip."""


@dataclass(frozen=True)
class Image:
    vmlinux: Path
    initramfs: Path
    kernel_release: str


@dataclass(frozen=True)
class GuestRun:
    """One boot: the script's exit code and output, the serial console, and the host's wall time (s) from qemu's
    start to its exit, with the guest's own uptime (s) at the chroot (the boot) and at power-off."""

    rc: int
    output: str
    console: str
    wall_s: float
    boot_s: float | None
    done_s: float | None


def missing_tools() -> list[str]:
    """The host commands a build and a boot need, of those absent."""
    tools = ("qemu-system-x86_64", "apt-get", "apt-cache", "dpkg", "depmod", "modprobe", "cpio", "busybox")
    return [t for t in tools if shutil.which(t) is None]


def kernel_package() -> str:
    """The versioned image package ``linux-image-amd64`` depends on (e.g. ``linux-image-6.1.0-58-amd64``)."""
    out = _run(["apt-cache", "depends", "linux-image-amd64"])
    for line in out.splitlines():
        name = line.strip().removeprefix("Depends:").strip()
        if line.strip().startswith("Depends:") and name.startswith("linux-image-"):
            return name
    raise GuestUnavailable(f"apt-cache depends linux-image-amd64 names no linux-image package:\n{out}")


def recipe_digest() -> str:
    """What a built image depends on besides the kernel: the module list and the init script."""
    return hashlib.sha256(json.dumps([MODULES, INIT]).encode()).hexdigest()[:16]


def build(cache: Path = CACHE, lock_timeout_s: float = 600.0, log=print) -> Image:
    """The guest's kernel and initramfs in ``cache``, built unless the stamp says they are (waits for a build in
    progress, up to ``lock_timeout_s``)."""
    if missing := missing_tools():
        raise GuestUnavailable(f"missing on this host: {' '.join(missing)}")
    cache.mkdir(parents=True, exist_ok=True)
    with (cache / "build.lock").open("w") as lock:
        deadline = time.monotonic() + lock_timeout_s
        while True:
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() > deadline:
                    raise GuestUnavailable(f"a build in {cache} held its lock over {lock_timeout_s} s") from None
                time.sleep(1.0)
        stamp = cache / "image.json"
        if stamp.exists():
            built = json.loads(stamp.read_text())
            if built.get("recipe") == recipe_digest() and all((cache / f).exists() for f in built["files"]):
                return Image(cache / "vmlinux", cache / "initramfs.gz", built["kernel_release"])
        t0 = time.monotonic()
        image = _build(cache, log)
        stamp.write_text(json.dumps({"recipe": recipe_digest(), "kernel_release": image.kernel_release,
                                     "files": ["vmlinux", "initramfs.gz"],
                                     "build_s": round(time.monotonic() - t0, 1)}) + "\n")
        log(f"vcan guest built in {time.monotonic() - t0:.1f} s: {image}")
        return image


def _build(cache: Path, log) -> Image:
    package = kernel_package()
    release = package.removeprefix("linux-image-")
    work = cache / "build"
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir()
    log(f"apt-get download {package}")
    _run(["apt-get", "download", package], cwd=work)
    deb = next(work.glob(f"{package}_*.deb"))
    kroot = work / "kroot"
    _run(["dpkg", "-x", str(deb), str(kroot)])
    _run(["depmod", "-b", str(kroot), release])
    vmlinuz = (kroot / "boot" / f"vmlinuz-{release}").read_bytes()
    start = vmlinuz.find(b"\xfd7zXZ\x00")
    if start < 0:
        raise GuestUnavailable(f"vmlinuz-{release} holds no xz stream to decompress")
    (cache / "vmlinux").write_bytes(lzma.LZMADecompressor().decompress(vmlinuz[start:]))
    ir = work / "initramfs"
    for d in ("bin", "proc", "sys", "dev", "modules", "newroot"):
        (ir / d).mkdir(parents=True)
    shutil.copy2(shutil.which("busybox"), ir / "bin" / "busybox")
    order = []
    for module in MODULES:
        shown = _run(["modprobe", "-d", str(kroot), "-S", release, "--show-depends", module])
        for line in shown.splitlines():
            if line.startswith("insmod "):
                ko = Path(line.split()[1])
                name = ko.name.removesuffix(".ko")
                if name not in order:
                    order.append(name)
                    shutil.copy2(ko, ir / "modules" / ko.name)
    (ir / "modules.order").write_text("\n".join(order) + "\n")
    (ir / "init").write_text(INIT)
    (ir / "init").chmod(0o755)
    files = sorted(str(p.relative_to(ir)) for p in ir.rglob("*"))
    archive = subprocess.run(["cpio", "-o", "-H", "newc", "--quiet"], cwd=ir, input="\n".join(files).encode(),
                             capture_output=True, check=True).stdout
    (cache / "initramfs.gz").write_bytes(gzip.compress(archive, compresslevel=1))
    shutil.rmtree(work)
    return Image(cache / "vmlinux", cache / "initramfs.gz", release)


def tsc_khz() -> int:
    """The host's TSC rate in kHz (cpu MHz of /proc/cpuinfo), for ``tsc_early_khz``."""
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("cpu MHz"):
            return int(float(line.split(":")[1]) * 1000)
    raise GuestUnavailable("no 'cpu MHz' in /proc/cpuinfo")


def qemu_command(image: Image, share: Path, memory_mb: int = MEMORY_MB) -> list[str]:
    """qemu's command line: microvm under TCG, one vCPU, the host root read-only and ``share`` writable."""
    return ["qemu-system-x86_64", "-M", "microvm", "-accel", "tcg", "-cpu", "max", "-smp", "1", "-m", str(memory_mb),
            "-nodefaults", "-display", "none", "-serial", "stdio", "-no-reboot",
            "-kernel", str(image.vmlinux), "-initrd", str(image.initramfs),
            "-fsdev", "local,id=hostroot,path=/,security_model=none,readonly=on,multidevs=remap",
            "-device", "virtio-9p-device,fsdev=hostroot,mount_tag=hostroot",
            "-fsdev", f"local,id=share,path={share},security_model=none",
            "-device", "virtio-9p-device,fsdev=share,mount_tag=share",
            "-append", f"tsc_early_khz={tsc_khz()} console=ttyS0 quiet panic=-1 epg.share={share}"]


def boot(image: Image, share: Path, script: str, env: dict[str, str], timeout_s: float = 600.0,
         memory_mb: int = MEMORY_MB) -> GuestRun:
    """Boot the guest and run ``script`` (bash) chrooted into the host root with ``env``, ``share`` writable at its
    host path; returns when the guest powers off."""
    share = share.resolve()
    share.mkdir(parents=True, exist_ok=True)
    for f in ("out.txt", "rc"):
        (share / f).unlink(missing_ok=True)
    exports = "".join(f"export {k}={_quote(v)}\n" for k, v in env.items())
    (share / "run.sh").write_text(exports + script)
    t0 = time.monotonic()
    try:
        done = subprocess.run(qemu_command(image, share, memory_mb), capture_output=True, text=True,
                              timeout=timeout_s, stdin=subprocess.DEVNULL)
        console = done.stdout + done.stderr
    except subprocess.TimeoutExpired as exc:
        console = (exc.stdout or b"").decode(errors="replace") if isinstance(exc.stdout, bytes) else exc.stdout or ""
        raise GuestUnavailable(f"the guest did not power off within {timeout_s} s:\n{console[-4000:]}") from None
    wall = time.monotonic() - t0
    rc_file = share / "rc"
    if not rc_file.exists():
        raise GuestUnavailable(f"the guest ran no script (qemu exit {done.returncode}); console:\n{console[-4000:]}")
    output = (share / "out.txt").read_text(errors="replace")
    return GuestRun(int(rc_file.read_text().strip().removeprefix("rc=")), output, console, wall,
                    _uptime(console, "chroot at uptime"), _uptime(console, "done at uptime"))


def _uptime(console: str, marker: str) -> float | None:
    for line in console.splitlines():
        if marker in line:
            return float(line.split(marker)[1].split()[0])
    return None


def _quote(value: str) -> str:
    return "'" + value.replace("'", "'\\''") + "'"


def _run(cmd: list[str], cwd: Path | None = None) -> str:
    try:
        done = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=600)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise GuestUnavailable(f"{' '.join(cmd)}: {exc}") from None
    if done.returncode:
        raise GuestUnavailable(f"{' '.join(cmd)} failed ({done.returncode}): {done.stderr.strip()[-2000:]}")
    return done.stdout


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Build the vcan guest's kernel and initramfs (once, cached).")
    parser.add_argument("command", choices=["build"])
    parser.add_argument("--cache", type=Path, default=CACHE)
    args = parser.parse_args(argv)
    try:
        image = build(args.cache)
    except GuestUnavailable as exc:
        print(f"vcan guest: {exc}", file=sys.stderr)
        return 1
    print(f"vcan guest ready: {image.vmlinux} ({image.kernel_release}), {image.initramfs}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
