"""Result.load: one exception type (ResultFileError, naming the file) for every bad file, and nothing
decompressed before the names, the meta and each array's header have been checked."""
import io
import json
import os
import tracemalloc
import warnings
import zipfile

import numpy as np
import pytest

import rmfac
from rmfac.errors import ResultFileError, ResultFileNotFoundError
from rmfac.sim.result import Result


@pytest.fixture(scope="module")
def lf():
    """A leader-follower run of the resilient scheme (y0 and the observer arrays)."""
    return rmfac.simulate(rmfac.paper_scenario("leader-follower", steps=25))


def _parts(res):
    """The entries Result.save writes: {name: array}, meta as a 0-d text array."""
    parts = {"meta": np.array(json.dumps(res.meta))}
    parts.update(res.arrays)
    return parts


def _zip(path, members, compression=zipfile.ZIP_STORED):
    """A zip archive of raw members {name.npy: bytes} (what np.savez writes, built by hand)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)          # duplicate names, on purpose
        with zipfile.ZipFile(path, "w", compression=compression) as zf:
            for name, data in members:
                zf.writestr(name, data)
    return path


def _npy(a):
    buf = io.BytesIO()
    np.lib.format.write_array(buf, np.asanyarray(a), allow_pickle=True)
    return buf.getvalue()


def _header(shape, descr="<f8"):
    """A .npy header alone, declaring ``shape`` (the data is up to the caller)."""
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": descr, "fortran_order": False, "shape": tuple(shape)})
    return buf.getvalue()


def _members(res, **replace):
    """The members of res's result file, with some replaced (bytes) or dropped (None)."""
    out = []
    for name, a in _parts(res).items():
        data = replace.pop(name, _npy(a))
        if data is not None:
            out.append((f"{name}.npy", data))
    out.extend((f"{name}.npy", data) for name, data in replace.items())
    return out


def _refused(path, *words):
    with pytest.raises(ResultFileError) as info:
        Result.load(path)
    msg = str(info.value)
    assert str(path) in msg, msg
    assert info.value.path == str(path)
    assert "\n" not in msg and len(msg) < 600, msg
    for w in words:
        assert w in msg, msg
    return msg


# ---------------------------------------------------------------------------------------------- good files

@pytest.mark.parametrize("name, scheme", [("leader-follower", "resilient"), ("leaderless", "mfac")])
def test_good_file_round_trips(tmp_path, name, scheme):
    res = rmfac.simulate(rmfac.paper_scenario(name, scheme=scheme, steps=25))
    back = Result.load(res.save(tmp_path / "r.npz"))
    assert list(back.arrays) == list(res.arrays) and back.meta == res.meta
    for k, a in res.arrays.items():
        assert back.arrays[k].dtype == a.dtype and back.arrays[k].flags.writeable
        np.testing.assert_array_equal(back.arrays[k], a)
    assert _same(back.metrics, res.metrics)


def _same(a, b):
    """Equal dicts of metrics (NaN equal to NaN)."""
    def key(v):
        return "nan" if isinstance(v, float) and v != v else v
    return {k: key(v) for k, v in a.items()} == {k: key(v) for k, v in b.items()}


def test_diverged_run_round_trips(tmp_path):
    sc = rmfac.paper_scenario("leader-follower", steps=20).replace_controller(phi0=[[1e160, 0], [0, -1]])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = rmfac.simulate(sc)
    back = Result.load(res.save(tmp_path / "d.npz"))
    assert back.diverged_at == res.diverged_at == 1
    np.testing.assert_array_equal(back.y, res.y)


def test_big_endian_arrays_are_read(tmp_path, lf):
    members = _members(lf, y=_npy(lf.y.astype(">f8")))
    back = Result.load(_zip(tmp_path / "be.npz", members))
    assert back.y.dtype == np.float64 and back.y.dtype.isnative
    np.testing.assert_array_equal(back.y, lf.y)


def test_compressed_file_is_read(tmp_path, lf):
    back = Result.load(_zip(tmp_path / "c.npz", _members(lf), compression=zipfile.ZIP_DEFLATED))
    np.testing.assert_array_equal(back.u, lf.u)


# ---------------------------------------------------------------------------------------------- not a result file

def test_missing_file_is_both_a_result_file_error_and_file_not_found(tmp_path):
    f = tmp_path / "missing.npz"
    msg = _refused(f, "no such file")
    with pytest.raises(FileNotFoundError) as info:
        Result.load(f)
    assert isinstance(info.value, ResultFileNotFoundError) and isinstance(info.value, ValueError)
    assert info.value.errno == 2 and str(info.value) == msg


def test_folder(tmp_path):
    _refused(tmp_path, "folder")


def test_empty_file(tmp_path):
    f = tmp_path / "e.npz"
    f.write_bytes(b"")
    _refused(f, "empty")


def test_text_file_is_not_called_pickled_data(tmp_path):
    f = tmp_path / "t.npz"
    f.write_text("steps = 10\n[controller]\nscheme = 'mfac'\n")
    msg = _refused(f, "text file")
    assert "pickle" not in msg


def test_binary_junk(tmp_path):
    f = tmp_path / "j.npz"
    f.write_bytes(bytes(range(256)) * 8)
    _refused(f, "not a zip archive")


def test_npy_file(tmp_path):
    f = tmp_path / "a.npy"
    np.save(f, np.zeros(3))
    _refused(f, ".npy file")


@pytest.mark.parametrize("keep", [10, 3000, 0.5, -22])
def test_truncated_file(tmp_path, lf, keep):
    f = tmp_path / "r.npz"
    lf.save(f)
    data = f.read_bytes()
    n = int(len(data) * keep) if isinstance(keep, float) else keep          # a fraction, or bytes (from the end if < 0)
    f.write_bytes(data[:n])
    _refused(f)


@pytest.mark.parametrize("compression", [zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED])
def test_damaged_array_data(tmp_path, lf, compression):
    """The directory is intact but a member's bytes are not: a CRC or zlib error, reported as damage."""
    f = _zip(tmp_path / "r.npz", _members(lf), compression=compression)
    with zipfile.ZipFile(f) as zf:
        info = zf.getinfo("phi_hat.npy")
    data = bytearray(f.read_bytes())
    start = info.header_offset + 30 + len(info.filename) + len(info.extra)
    mid = start + info.compress_size // 2 + 200
    data[mid:mid + 64] = bytes(64 * [0x5A])
    f.write_bytes(bytes(data))
    _refused(f, "phi_hat")


def test_no_meta(tmp_path):
    f = tmp_path / "r.npz"
    np.savez(f, y=np.zeros(3))
    _refused(f, "no 'meta'")


def test_meta_not_json(tmp_path, lf):
    _refused(_zip(tmp_path / "r.npz", _members(lf, meta=_npy(np.array("{not json")))), "not JSON")


@pytest.mark.parametrize("meta, words", [
    ([1, 2], ("meta is an array",)),
    ({"a": 1}, ("'scenario'", "'version'")),
    ("text", ("meta is a string",)),
])
def test_foreign_meta(tmp_path, lf, meta, words):
    _refused(_zip(tmp_path / "r.npz", _members(lf, meta=_npy(np.array(json.dumps(meta))))), *words)


def _with_meta(lf, tmp_path, change):
    meta = json.loads(json.dumps(lf.meta))
    change(meta)
    return _zip(tmp_path / "r.npz", _members(lf, meta=_npy(np.array(json.dumps(meta)))))


@pytest.mark.parametrize("change, words", [
    (lambda m: m["scenario"].update(steps="25"), ("scenario.steps",)),
    (lambda m: m["scenario"].update(steps=True), ("scenario.steps",)),
    (lambda m: m["scenario"].pop("controller"), ("scenario.controller",)),
    (lambda m: m["scenario"]["controller"].update(phi0=[[1, 0], [0]]), ("phi0",)),
    (lambda m: m["scenario"]["controller"].update(u_init="zeros"), ("u_init",)),
    (lambda m: m["scenario"]["controller"].update(eta=[0.1, 0.2, 0.3]), ("eta",)),
    (lambda m: m["scenario"]["controller"].update(mu=None), ("mu",)),
    (lambda m: m["scenario"]["controller"].update(Ly=1), ("Ly",)),
    (lambda m: m.update(diverged_at=26), ("diverged_at",)),
    (lambda m: m.update(diverged_at=2.5), ("diverged_at",)),
    (lambda m: m.update(version=1), ("version",)),
    (lambda m: m.update(source=3), ("source",)),
])
def test_meta_of_the_wrong_kind(tmp_path, lf, change, words):
    _refused(_with_meta(lf, tmp_path, change), "meta", *words)


def test_meta_that_disagrees_with_the_arrays(tmp_path, lf):
    """A meta of 40 steps for arrays of 25: every array's shape is checked against the meta."""
    _refused(_with_meta(lf, tmp_path, lambda m: m["scenario"].update(steps=40)), "'y'", "(26, 6, 2)", "(41, 6, 2)")
    leaderless = _with_meta(lf, tmp_path, lambda m: m["scenario"].pop("leader"))
    _refused(leaderless, "unexpected array 'y0'")


def test_missing_and_unexpected_arrays(tmp_path, lf):
    _refused(_zip(tmp_path / "a.npz", _members(lf, u=None)), "no array 'u'")
    _refused(_zip(tmp_path / "b.npz", _members(lf, chi_hat=None)), "no array 'chi_hat'")
    _refused(_zip(tmp_path / "c.npz", _members(lf, extra=_npy(np.zeros(3)))), "unexpected array 'extra'")
    _refused(_zip(tmp_path / "d.npz", _members(lf) + [("notes.txt", b"hi")]), "unexpected entry 'notes.txt'")
    _refused(_zip(tmp_path / "e.npz", _members(lf) + [("u.npy", _npy(lf.u))]), "twice")


@pytest.mark.parametrize("name, value, words", [
    ("y", lambda r: r.y.astype(np.float32), ("'y'", "float32", "float64")),
    ("y", lambda r: r.y.astype(np.int64), ("'y'", "int64")),
    ("reset", lambda r: r.reset.astype(float), ("'reset'", "bool")),
    ("u", lambda r: r.u[:-1], ("'u'", "(24, 6, 2)", "(25, 6, 2)")),
    ("u", lambda r: r.u[..., 0], ("'u'", "(25, 6)")),
    ("phi_hat", lambda r: np.zeros((25, 6, 2, 3)), ("'phi_hat'", "(25, 6, 2, 2)")),
    ("y", lambda r: np.array("text"), ("'y'", "dtype")),
])
def test_arrays_of_the_wrong_dtype_or_shape(tmp_path, lf, name, value, words):
    _refused(_zip(tmp_path / "r.npz", _members(lf, **{name: _npy(value(lf))})), *words)


def test_object_arrays_are_never_unpickled(tmp_path, lf):
    boom = np.empty(lf.y.shape, dtype=object)
    boom[...] = 0.0
    _refused(_zip(tmp_path / "a.npz", _members(lf, y=_npy(boom))), "'y'", "Python objects")
    _refused(_zip(tmp_path / "b.npz", _members(lf, meta=_npy(np.array(lf.meta, dtype=object)))), "'meta'", "objects")


def test_decompression_bomb_is_refused_from_the_header(tmp_path, lf):
    """A 24 GiB array in a small file: refused from its header, before anything is decompressed."""
    shape = (2 ** 28 + 1, 6, 2)
    bomb = _header(shape) + bytes(4 * 2 ** 20)                         # 4 MiB of zeros, deflated to a few KiB
    f = _zip(tmp_path / "bomb.npz", _members(lf, y=bomb), compression=zipfile.ZIP_DEFLATED)
    assert os.path.getsize(f) < 200_000
    tracemalloc.start()
    try:
        _refused(f, "'y'", "(268435457, 6, 2)", "(26, 6, 2)")
    finally:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    assert peak < 16 * 2 ** 20


def test_a_doctored_meta_does_not_make_a_bomb_pass(tmp_path, lf):
    """Meta and headers agree on a huge run, but the member holds far fewer bytes than its header
    declares: refused from the zip directory's size, before the array is allocated."""
    T = 10 ** 8
    meta = json.loads(json.dumps(lf.meta))
    meta["scenario"]["steps"] = T
    members = [("meta.npy", _npy(np.array(json.dumps(meta))))]
    for name, a in lf.arrays.items():
        shape = ((T + 1,) if name == "y" else (T,)) + a.shape[1:]
        members.append((f"{name}.npy", _header(shape, np.lib.format.dtype_to_descr(a.dtype)) + bytes(1000)))
    f = _zip(tmp_path / "big.npz", members, compression=zipfile.ZIP_DEFLATED)
    tracemalloc.start()
    try:
        _refused(f, "'y'", "header declares")
    finally:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    assert peak < 16 * 2 ** 20


def test_member_larger_than_its_header_says(tmp_path, lf):
    _refused(_zip(tmp_path / "r.npz", _members(lf, u=_npy(lf.u) + bytes(64))), "'u'", "header declares")


def test_bad_npy_header(tmp_path, lf):
    _refused(_zip(tmp_path / "a.npz", _members(lf, u=b"\x93NUMPY\x09\x00junk")), "'u'", "not a NumPy array")
    _refused(_zip(tmp_path / "b.npz", _members(lf, u=b"plain bytes, not .npy")), "'u'", "not a NumPy array")


def test_path_of_the_wrong_type():
    with pytest.raises(TypeError, match="^path: got 5, expected a file path"):
        Result.load(5)


def test_every_refusal_is_one_value_error_subclass(tmp_path, lf):
    """Code that caught ValueError (or OSError for a missing file) before keeps working."""
    f = tmp_path / "t.npz"
    f.write_text("hello")
    for path in (f, tmp_path / "missing.npz"):
        with pytest.raises(ValueError):
            Result.load(path)
    assert issubclass(ResultFileError, ValueError) and issubclass(ResultFileNotFoundError, OSError)
