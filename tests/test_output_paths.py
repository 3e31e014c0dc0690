"""Output paths: every verb refuses a folder it cannot write before doing any work; a full disk is one
message naming the path; written files get the mode open() gives them (docs/cli.md, "Command line").

Read-only folders and full disks are real: a tmpfs mounted read-only or filled up (root can write into
a folder of mode 0555, so a chmod alone would prove nothing there). Without the right to mount, a
non-root user gets a chmod 0555 folder, and the full-disk tests fall back as each says.
"""

from __future__ import annotations

import errno
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from aobench.cli import main
from aobench.errors import UserError
from aobench.fileio import WriteError, atomic_write, check_output_dir, check_output_file
from aobench.output import write_accessibility

ROOT = Path(__file__).resolve().parent.parent
GROOVE = ROOT / "scenes" / "groove.yaml"


def _mount_tmpfs(path: Path, options: str) -> bool:
    if os.geteuid() != 0 or shutil.which("mount") is None:
        return False
    return subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)], capture_output=True).returncode == 0


@pytest.fixture
def readonly_dir(tmp_path):
    folder = tmp_path / "readonly"
    folder.mkdir()
    if _mount_tmpfs(folder, "ro,size=64k"):
        yield folder
        subprocess.run(["umount", str(folder)], check=True)
    elif os.geteuid() != 0:
        folder.chmod(0o555)
        yield folder
        folder.chmod(0o755)
    else:
        pytest.skip("root without the right to mount a read-only tmpfs: no folder root cannot write into")


@pytest.fixture
def full_dir(tmp_path):
    """A folder on a 64 KiB tmpfs filled to the last block: every write of data fails with ENOSPC."""
    folder = tmp_path / "full"
    folder.mkdir()
    if not _mount_tmpfs(folder, "size=64k"):
        pytest.skip("cannot mount a tmpfs (needs root): no real full disk to write to")
    try:
        with open(folder / "filler", "wb") as fh:
            while True:
                fh.write(b"\0" * 4096)
                fh.flush()
    except OSError as exc:
        assert exc.errno == errno.ENOSPC
    yield folder
    subprocess.run(["umount", str(folder)], check=True)


# ---------------------------------------------------------------- file modes


@pytest.mark.parametrize(("umask", "mode"), [(0o022, 0o644), (0o077, 0o600)])
def test_written_files_get_the_mode_open_gives(tmp_path, umask, mode):
    """0666 less the umask, as open() and every other tool create files (mkstemp alone gives 0600)."""
    old = os.umask(umask)
    try:
        plain = atomic_write(tmp_path / "a.bin", lambda fh: fh.write(b"x"))
        npz = write_accessibility(tmp_path / "a.npz", np.zeros((2, 2), np.float32), {})
        png = write_accessibility(tmp_path / "a.png", np.zeros((2, 2), np.float32), {})
    finally:
        os.umask(old)
    for path in (plain, npz, png):
        assert path.stat().st_mode & 0o777 == mode, path


# ---------------------------------------------------------------- a full disk


def test_a_full_disk_is_a_write_error_naming_the_path(full_dir):
    target = full_dir / "sub" / "big.bin"
    with pytest.raises(WriteError, match=re.escape(f"cannot write {target}: No space left on device")) as info:
        atomic_write(target, lambda fh: fh.write(b"\1" * 200_000))
    assert info.value.__cause__ is None and info.value.__suppress_context__
    assert sorted(p.name for p in (full_dir / "sub").iterdir()) == []  # the temporary file is gone


def test_a_full_disk_inside_a_wrapping_writer_is_found(tmp_path):
    """Fallback without a tmpfs as well: zipfile (np.savez) and imageio may wrap the OSError; the chain
    is searched. The write callback raises ENOSPC as a full disk does."""

    def write(fh):
        try:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        except OSError as exc:
            raise RuntimeError("writer gave up") from exc

    with pytest.raises(WriteError, match="No space left on device"):
        atomic_write(tmp_path / "x.bin", write)
    assert list(tmp_path.iterdir()) == []


def test_cli_full_disk_is_one_message(full_dir, capsys):
    out = full_dir / "a.npz"
    assert main(["render", str(GROOVE), "--method", "ssao", "--param", "samples=4", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"aobench: error: cannot write {out}: No space left on device")
    assert "Traceback" not in err and err.count("\n") == 1


@pytest.mark.parametrize("verb", ["preview", "new-method"])
def test_cli_full_disk_names_the_file_of_each_writer(full_dir, capsys, verb):
    args = {
        "preview": ["preview", str(GROOVE), "--out", str(full_dir)],
        "new-method": ["new-method", "my_ao", "--dir", str(full_dir)],
    }[verb]
    assert main(args) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"aobench: error: cannot write {full_dir}/") and "No space left on device" in err
    assert "Traceback" not in err and err.count("\n") == 1


def test_cli_handler_turns_a_full_disk_met_by_any_writer_into_one_message(full_dir, capsys, monkeypatch):
    """A writer that does not go through atomic_write (a plugin's own file, say): here a real write to
    the full tmpfs in place of new-method's work, so the OSError is the kernel's own."""

    def write_directly(name, directory):
        with open(Path(directory) / "own.bin", "wb") as fh:
            fh.write(b"\1" * 200_000)

    monkeypatch.setattr("aobench.methods.skeleton.new_method", write_directly)
    assert main(["new-method", "my_ao", "--dir", str(full_dir)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("aobench: error: cannot write ") and "No space left on device" in err
    assert "Traceback" not in err and err.count("\n") == 1


# ---------------------------------------------------------------- refusing bad output paths up front


def test_check_output_dir(tmp_path, readonly_dir):
    (tmp_path / "file").write_text("x")
    assert check_output_dir(tmp_path / "new" / "deeper", "--out") == tmp_path / "new" / "deeper"
    assert not (tmp_path / "new").exists()  # nothing is created
    with pytest.raises(UserError, match=re.escape(f"--out {tmp_path / 'file'} exists and is not a folder")):
        check_output_dir(tmp_path / "file", "--out")
    with pytest.raises(UserError, match=re.escape(f"cannot be made: {tmp_path / 'file'} is not a folder")):
        check_output_dir(tmp_path / "file" / "sub", "--out")
    with pytest.raises(UserError, match=re.escape(f"is not writable: cannot create files in {readonly_dir} (")):
        check_output_dir(readonly_dir / "sub", "--out")
    with pytest.raises(UserError, match="is a folder, not a file"):
        check_output_file(tmp_path, "--out")


def _verbs(out_dir: Path, out_file: Path) -> dict[str, list[str]]:
    """Each verb with an output path, given a folder (out_dir) or file (out_file) it cannot write."""
    return {
        "render": ["render", str(GROOVE), "--method", "hbao", "--out", str(out_file)],
        "reference": ["reference", str(GROOVE), "--max-spp", "8", "--out", str(out_file)],
        "preview": ["preview", str(GROOVE), "--out", str(out_dir)],
        "new-method": ["new-method", "my_ao", "--dir", str(out_dir)],
        "stress": ["stress", "--quick", "--methods", "ssao", "--stressors", "radius", "--out", str(out_dir)],
        "report": ["report", str(out_dir.parent), "--out", str(out_dir)],
    }


@pytest.mark.parametrize("verb", ["render", "reference", "preview", "new-method", "stress", "report"])
@pytest.mark.parametrize("kind", ["read-only", "under a file"])
def test_every_verb_refuses_an_output_it_cannot_write_before_working(
    tmp_path, readonly_dir, capsys, monkeypatch, verb, kind
):
    if kind == "read-only":
        out_dir, out_file = readonly_dir / "out", readonly_dir / "a.npz"
    else:
        (tmp_path / "file").write_text("x")
        out_dir, out_file = tmp_path / "file" / "out", tmp_path / "file" / "a.npz"

    # any work before the check fails the test: loading a scene is the first step of every rendering verb
    def no_work(*_a, **_k):
        raise AssertionError("work was done before the output path was checked")

    monkeypatch.setattr("aobench.scene.loader.parse_yaml", no_work)
    monkeypatch.setattr("aobench.stress.runner.run_stress", no_work)
    monkeypatch.setattr("aobench.methods.skeleton.new_method", no_work)
    assert main(_verbs(out_dir, out_file)[verb]) == 1
    err = capsys.readouterr().err
    assert err.startswith("aobench: error: ") and "Traceback" not in err and err.count("\n") == 1
    assert ("is not writable" if kind == "read-only" else "is not a folder") in err
