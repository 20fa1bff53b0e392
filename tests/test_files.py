"""rmfac.files: outputs never replace what is not a regular file; folders and free space checked first."""
import os
import socket
import stat
import threading

import pytest

from rmfac.files import check_folder, check_out_file, write_atomic


def test_a_symlink_is_followed_and_kept(tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    target = real / "r.txt"
    target.write_text("old")
    link = tmp_path / "r.txt"
    link.symlink_to(target)
    write_atomic(link, "new")
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert target.read_text() == "new" and stat.S_ISREG(os.lstat(target).st_mode)
    assert sorted(os.listdir(real)) == ["r.txt"]                  # no temporary left beside the target


def test_a_dangling_symlink_creates_its_target(tmp_path):
    link = tmp_path / "r.csv"
    link.symlink_to(tmp_path / "made.csv")
    assert check_out_file(str(link), (".csv",)) is None
    write_atomic(link, "a,b\n")
    assert link.is_symlink() and (tmp_path / "made.csv").read_text() == "a,b\n"


def test_a_character_device_is_written_through_not_replaced():
    before = os.stat(os.devnull)
    write_atomic(os.devnull, b"x" * 1000)
    after = os.stat(os.devnull)
    assert stat.S_ISCHR(after.st_mode) and after.st_ino == before.st_ino and after.st_rdev == before.st_rdev
    assert check_out_file(os.devnull) is None


def test_a_fifo_is_written_through(tmp_path):
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(open(fifo, "rb").read()))
    reader.start()
    write_atomic(fifo, "through the pipe\n")
    reader.join(10)
    assert got == [b"through the pipe\n"] and stat.S_ISFIFO(os.lstat(fifo).st_mode)


def test_a_full_device_raises_enospc_and_leaves_it_a_device(tmp_path):
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full on this system")
    link = tmp_path / "r.npz"
    link.symlink_to("/dev/full")
    with pytest.raises(OSError) as e:
        write_atomic(link, b"x" * 100000)
    assert e.value.errno == 28                                   # ENOSPC
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)


def test_folders_sockets_and_missing_folders_are_refused_before_work(tmp_path):
    assert check_out_file(str(tmp_path), None) == f"--out {tmp_path}: is a folder, expected a file name"
    sock_path = tmp_path / "s.csv"
    s = socket.socket(socket.AF_UNIX)
    s.bind(str(sock_path))
    try:
        msg = check_out_file(str(sock_path), (".csv",))
        assert msg == f"--out {sock_path}: is not a regular file, a character device or a FIFO"
        with pytest.raises(OSError, match="refusing to replace it"):
            write_atomic(sock_path, "x")
        assert stat.S_ISSOCK(os.lstat(sock_path).st_mode)
    finally:
        s.close()
    missing = tmp_path / "no" / "r.csv"
    assert check_out_file(str(missing), (".csv",)) == f"--out {missing}: folder {tmp_path / 'no'} does not exist"
    f = tmp_path / "file"
    f.write_text("")
    assert check_out_file(str(f / "r.csv"), (".csv",)) == f"--out {f / 'r.csv'}: {f} is not a folder"


def test_free_space_and_writability(tmp_path, monkeypatch):
    free = __import__("shutil").disk_usage(tmp_path).free
    assert check_out_file(str(tmp_path / "r.csv"), (".csv",), size=1000) is None
    msg = check_out_file(str(tmp_path / "r.csv"), (".csv",), size=free * 4)
    assert msg.startswith(f"--out {tmp_path / 'r.csv'}: the output needs about ") and "free" in msg
    # root may write anywhere, so an unwritable folder is simulated at the permission check itself
    real_access = os.access
    monkeypatch.setattr(os, "access", lambda p, mode: False if str(p) == str(tmp_path) else real_access(p, mode))
    assert check_folder(str(tmp_path)) == f"--out {tmp_path}: folder {tmp_path} is not writable"


def test_disk_full_after_the_work_is_one_line_status_1(tmp_path, capsys):
    """rmfac simulate into a full device: the run completes, the write fails with ENOSPC, the command
    prints one line naming the file and exits 1."""
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full on this system")
    from rmfac.cli.commands import main

    link = tmp_path / "r.npz"
    link.symlink_to("/dev/full")
    lf = os.path.join(os.path.dirname(__file__), "..", "examples", "scenarios", "leader_follower.toml")
    assert main(["simulate", lf, "--steps", "20", "--out", str(link)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == "rmfac: error: /dev/full: No space left on device"
    assert sorted(os.listdir(tmp_path)) == ["r.npz"] and link.is_symlink()


def test_output_folders_are_checked_before_any_work(tmp_path, monkeypatch, capsys):
    """reproduce, report, attack and plot: an output folder that is a file, has no parent, is not
    writable or lacks room is one line and status 2 before anything runs."""
    from rmfac.cli.commands import main
    from rmfac.files import check_out_folder

    f = tmp_path / "file"
    f.write_text("")
    assert check_out_folder(str(f)) == f"--out {f}: exists and is not a folder"
    assert check_out_folder(str(tmp_path / "no" / "rep")) == f"--out {tmp_path / 'no' / 'rep'}: folder " \
                                                             f"{tmp_path / 'no'} does not exist"
    assert check_out_folder(str(tmp_path / "new")) is None and check_out_folder(str(tmp_path)) is None
    free = __import__("shutil").disk_usage(tmp_path).free
    assert "the output needs about" in check_out_folder(str(tmp_path / "new"), size=free * 4)
    real_access = os.access
    ro = tmp_path / "ro"
    ro.mkdir()
    monkeypatch.setattr(os, "access", lambda p, mode: False if str(p) == str(ro) else real_access(p, mode))
    assert check_out_folder(str(ro / "rep")) == f"--out {ro / 'rep'}: folder {ro} is not writable"
    assert check_out_folder(str(ro)) == f"--out {ro}: folder {ro} is not writable"
    lf = os.path.join(os.path.dirname(__file__), "..", "examples", "scenarios", "leader_follower.toml")
    sweep_csv = tmp_path / "sw.csv"
    sweep_csv.write_text("point\n")            # never read: the folder is refused first
    for argv in (["reproduce", "--steps", "20", "--out", str(ro / "rep")],
                 ["report", str(sweep_csv), "--out", str(ro / "rep")],
                 ["attack", lf, "--steps", "20", "--out", str(ro / "rep")],
                 ["plot", str(sweep_csv), "--out", str(ro / "rep")]):
        capsys.readouterr()
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert err == [f"rmfac: error: --out {ro / 'rep'}: folder {ro} is not writable"], (argv, err)
    assert sorted(os.listdir(tmp_path)) == ["file", "ro", "sw.csv"] and os.listdir(ro) == []
