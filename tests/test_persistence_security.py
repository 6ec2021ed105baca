"""persistence.load inspects a skops archive before skops reads anything: decompression bombs and
repeated references are refused within a few megabytes, only the package's own types (no numpy
ufuncs) are trusted, the writing version is recorded and checked, and damaged files get a
message naming the file and the problem."""

import io
import json
import pickle
import re
import tracemalloc
import warnings
import zipfile

import numpy as np
import pytest
from conftest import make_demos
from numpy.testing import assert_array_equal

import sklearn_tpgmr
from sklearn_tpgmr import TPGMR, AlphaTPGMR
from sklearn_tpgmr.model_selection import GoldenSectionSearchCV
from sklearn_tpgmr.persistence import MAX_BYTES, dump, load

sio = pytest.importorskip("skops.io")
from skops.io.exceptions import UntrustedTypesFoundException  # noqa: E402

# A refusal must not read the arrays: a few megabytes at most (the file's directory and schema).
REFUSAL_PEAK_BYTES = 8 * 2**20


@pytest.fixture(scope="module")
def demos():
    return make_demos(4, 30)


@pytest.fixture(scope="module")
def model(demos):
    X, F = demos
    return TPGMR(3).fit(X, F)


def _members(path):
    with zipfile.ZipFile(path) as archive:
        return {info.filename: archive.read(info) for info in archive.infolist()}


def _write(path, members, compression=zipfile.ZIP_STORED):
    with zipfile.ZipFile(path, "w", compression=compression) as archive:
        for name, content in members.items():
            archive.writestr(name, content)
    return path


def _schema(members):
    return json.loads(members["schema.json"])


def _array_node(schema, attribute):
    return schema["content"]["content"][attribute]


def _peak_bytes_of(call):
    """Peak traced allocation (NumPy's buffers included) while ``call`` runs."""
    tracemalloc.start()
    try:
        call()
    finally:
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    return peak


def _refusal_peak(path, error, match, **kwargs):
    def call():
        with pytest.raises(error, match=match):
            load(path, **kwargs)

    return _peak_bytes_of(call)


def _npy_header(n_values):
    buffer = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        buffer, {"descr": "<f8", "fortran_order": False, "shape": (n_values,)}
    )
    return buffer.getvalue()


def test_a_decompression_bomb_is_refused_before_anything_is_read(model, tmp_path):
    # A genuine model whose means_ is replaced by compressed zeros expanding past the default
    # limit: a 1 MB file of trusted types only, that skops would expand to 270 MB.
    genuine = tmp_path / "genuine.skops"
    dump(model, genuine)
    members = _members(genuine)
    means = _array_node(_schema(members), "means_")["file"]
    n_values = MAX_BYTES // 8 + 2**20
    bomb = tmp_path / "bomb.skops"
    with zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as archive:
        for name, content in members.items():
            if name != means:
                archive.writestr(name, content)
        with archive.open(means, "w", force_zip64=True) as member:
            member.write(_npy_header(n_values))
            chunk = bytes(2**22)
            for _ in range(n_values * 8 // len(chunk)):
                member.write(chunk)
    assert bomb.stat().st_size < 2 * 2**20
    with zipfile.ZipFile(bomb) as archive:
        assert archive.getinfo(means).file_size > MAX_BYTES
    peak = _refusal_peak(
        bomb,
        ValueError,
        r"bomb\.skops: \d+\.npy expands \d+ bytes to \d+ \(ratio \d+, limit max_ratio=100\)",
    )
    assert peak < REFUSAL_PEAK_BYTES, peak
    # Raising the ratio limit is not enough: the total is over max_bytes too.
    peak = _refusal_peak(bomb, ValueError, "max_bytes", max_ratio=1e6)
    assert peak < REFUSAL_PEAK_BYTES, peak


def test_repeated_references_to_one_array_count_every_time(model, tmp_path):
    # One stored (uncompressed, ratio 1) 1 MiB array named 40 times by the schema, plus an
    # untrusted type: skops would read it 40 times before reaching the refusal.
    genuine = tmp_path / "genuine.skops"
    dump(model, genuine)
    members = _members(genuine)
    schema = _schema(members)
    node = _array_node(schema, "means_")
    big = io.BytesIO()
    np.save(big, np.ones(2**17))
    members[node["file"]] = big.getvalue()
    copies = []
    for k in range(40):
        copies.append({**node, "__id__": 10**9 + k})
    schema["content"]["content"]["copies_"] = {
        "__class__": "list",
        "__module__": "builtins",
        "__loader__": "ListNode",
        "content": copies
        + [{"__class__": "system", "__module__": "os", "__loader__": "FunctionNode", "__id__": 1}],
        "__id__": 10**9 + 99,
    }
    members["schema.json"] = json.dumps(schema).encode()
    path = _write(tmp_path / "repeated.skops", members)
    assert path.stat().st_size < 2 * 2**20
    limit = 20 * 2**20
    peak = _refusal_peak(path, ValueError, "counting each reference", max_bytes=limit)
    assert peak < REFUSAL_PEAK_BYTES, peak
    # Within a raised limit the sizes pass, and the untrusted os.system is still refused.
    with pytest.raises(UntrustedTypesFoundException, match="os.system"):
        load(path, max_bytes=50 * 2**20)


def test_limits_are_validated(model, tmp_path):
    path = tmp_path / "model.skops"
    dump(model, path)
    with pytest.raises(ValueError, match="max_bytes must be a number >= 1; found 0"):
        load(path, max_bytes=0)
    with pytest.raises(ValueError, match="max_ratio must be a number >= 1; found True"):
        load(path, max_ratio=True)
    with pytest.raises(ValueError, match=r"model\.skops is \d+ bytes, more than the limit"):
        load(path, max_bytes=1000)


def test_numpy_ufuncs_are_not_trusted_by_default(demos, tmp_path):
    X, F = demos
    search = GoldenSectionSearchCV(
        AlphaTPGMR(2), "gamma", (-2.0, 0.0), cv=2, scoring=np.multiply, max_iter=2
    )
    path = tmp_path / "search.skops"
    dump(search, path)
    # skops's name for it: numpy.multiply, or numpy.core._multiarray_umath.multiply on NumPy < 2
    name = f"{pickle.whichmodule(np.multiply, 'multiply')}.multiply"
    assert name not in sio.get_untrusted_types(file=path)  # skops trusts it
    with pytest.raises(UntrustedTypesFoundException, match=re.escape(name)):
        load(path)
    assert load(path, trusted=[np.multiply]).scoring is np.multiply
    assert load(path, trusted=[name]).scoring is np.multiply


def test_other_estimators_are_not_trusted_by_default(model, tmp_path):
    from sklearn.linear_model import LinearRegression

    path = tmp_path / "bundle.skops"
    dump({"model": model, "other": LinearRegression()}, path)
    with pytest.raises(UntrustedTypesFoundException, match="LinearRegression"):
        load(path)


def test_dump_records_the_version_and_load_warns_on_another(model, demos, tmp_path):
    path = tmp_path / "model.skops"
    dump(model, path)
    members = _members(path)
    recorded = json.loads(members["sklearn_tpgmr.json"])
    assert recorded["sklearn_tpgmr"] == sklearn_tpgmr.__version__
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load(path)  # same version: silent
    members["sklearn_tpgmr.json"] = json.dumps({**recorded, "sklearn_tpgmr": "0.0.1"}).encode()
    old = _write(tmp_path / "old.skops", members)
    with pytest.warns(
        UserWarning, match=rf"sklearn_tpgmr 0\.0\.1 .* sklearn_tpgmr {sklearn_tpgmr.__version__}"
    ):
        loaded = load(old)
    assert_array_equal(loaded.predict(demos[1]), model.predict(demos[1]))
    members["sklearn_tpgmr.json"] = b"not json"
    unreadable = _write(tmp_path / "unreadable.skops", members)
    with pytest.warns(UserWarning, match="written by sklearn_tpgmr None"):
        load(unreadable)


def test_damaged_files_are_named_with_their_problem(model, tmp_path):
    path = tmp_path / "model.skops"
    dump(model, path)
    members = _members(path)
    means = _array_node(_schema(members), "means_")["file"]

    missing = _write(tmp_path / "missing.skops", {k: v for k, v in members.items() if k != means})
    with pytest.raises(ValueError, match=rf"missing\.skops: .*{means}, which the archive lacks"):
        load(missing)

    data = path.read_bytes()
    truncated = tmp_path / "truncated.skops"
    truncated.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match=r"truncated\.skops is a damaged or truncated skops file"):
        load(truncated)

    flipped = bytearray(data)
    start = data.index(members[means]) + len(members[means]) // 2
    flipped[start : start + 8] = bytes(8 * [0xFF])
    corrupted = tmp_path / "corrupted.skops"
    corrupted.write_bytes(bytes(flipped))
    with pytest.raises(ValueError, match=r"corrupted\.skops is a damaged skops file"):
        load(corrupted)

    bad = _write(tmp_path / "bad.skops", {**members, "schema.json": b'{"protocol": 2, '})
    with pytest.raises(ValueError, match=r"bad\.skops: schema.json is not valid JSON"):
        load(bad)

    header = bytearray(members[means])
    header[header.index(b"(") : header.index(b")") + 1] = b"(9,)".ljust(
        header.index(b")") + 1 - header.index(b"("), b" "
    )
    edited = _write(tmp_path / "edited.skops", {**members, means: bytes(header)})
    with pytest.raises(ValueError, match=r"edited\.skops: .* declares shape \(9,\)"):
        load(edited)

    with pytest.raises(IsADirectoryError, match="is a directory, not a skops file"):
        load(tmp_path)


def test_file_objects_and_trusted_none(model, demos, tmp_path):
    buffer = io.BytesIO()
    dump(model, buffer)
    buffer.seek(0)
    loaded = load(buffer, trusted=None)
    assert_array_equal(loaded.predict(demos[1]), model.predict(demos[1]))
    with open(tmp_path / "model.skops", "wb") as handle:
        dump(model, handle)
    with open(tmp_path / "model.skops", "rb") as handle:
        assert_array_equal(load(handle).predict(demos[1]), model.predict(demos[1]))
    with pytest.raises(TypeError, match=r"trusted must hold type names .*found 3"):
        load(tmp_path / "model.skops", trusted=[3])
