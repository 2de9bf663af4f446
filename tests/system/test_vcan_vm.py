"""The vcan guest's harness without booting: a build that is done is not redone, a changed recipe is, and a build
in progress (the lock held) is waited for, up to a limit."""

from __future__ import annotations

import fcntl
import json

import pytest
import vcan_vm


def _built(cache, recipe: str) -> None:
    cache.mkdir(parents=True, exist_ok=True)
    for f in ("vmlinux", "initramfs.gz"):
        (cache / f).write_bytes(b"x")
    (cache / "image.json").write_text(json.dumps({"recipe": recipe, "kernel_release": "6.1.0-test",
                                                  "files": ["vmlinux", "initramfs.gz"]}))


@pytest.fixture
def no_tools_missing(monkeypatch):
    monkeypatch.setattr(vcan_vm, "missing_tools", lambda: [])


def test_a_finished_build_is_reused(tmp_path, monkeypatch, no_tools_missing):
    _built(tmp_path, vcan_vm.recipe_digest())
    monkeypatch.setattr(vcan_vm, "_build", lambda cache, log: pytest.fail("rebuilt a finished build"))
    image = vcan_vm.build(tmp_path)
    assert (image.vmlinux, image.initramfs, image.kernel_release) == (
        tmp_path / "vmlinux", tmp_path / "initramfs.gz", "6.1.0-test")


def test_a_changed_recipe_is_rebuilt(tmp_path, monkeypatch, no_tools_missing):
    _built(tmp_path, "an older recipe")
    calls = []

    def build(cache, log):
        calls.append(cache)
        return vcan_vm.Image(cache / "vmlinux", cache / "initramfs.gz", "6.1.0-new")

    monkeypatch.setattr(vcan_vm, "_build", build)
    assert vcan_vm.build(tmp_path, log=lambda s: None).kernel_release == "6.1.0-new"
    assert calls == [tmp_path]
    assert json.loads((tmp_path / "image.json").read_text())["recipe"] == vcan_vm.recipe_digest()


def test_a_build_in_progress_is_waited_for_up_to_the_limit(tmp_path, no_tools_missing):
    with (tmp_path / "build.lock").open("w") as held:
        fcntl.flock(held, fcntl.LOCK_EX)
        with pytest.raises(vcan_vm.GuestUnavailable, match="held its lock"):
            vcan_vm.build(tmp_path, lock_timeout_s=0.5)


def test_missing_tools_are_named(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(vcan_vm.GuestUnavailable, match="qemu-system-x86_64"):
        vcan_vm.build(tmp_path / "cache")


def test_the_guest_boots_microvm_under_tcg_with_the_shares(tmp_path):
    cmd = vcan_vm.qemu_command(vcan_vm.Image(tmp_path / "vmlinux", tmp_path / "initramfs.gz", "r"), tmp_path)
    assert cmd[cmd.index("-M") + 1] == "microvm" and cmd[cmd.index("-accel") + 1] == "tcg"
    assert int(cmd[cmd.index("-m") + 1]) >= 3072
    assert f"local,id=share,path={tmp_path},security_model=none" in cmd
    append = cmd[cmd.index("-append") + 1].split()
    assert f"epg.share={tmp_path}" in append and int(append[0].removeprefix("tsc_early_khz=")) > 0
