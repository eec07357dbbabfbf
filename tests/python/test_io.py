"""read / write / load_surfels / generate, argument checking and surfelwave.Error."""
import pickle

import numpy as np
import pytest

import surfelwave


def test_read_gives_the_attributes_of_a_generated_file(blob_ply):
    s = surfelwave.read(blob_ply)
    assert sorted(s) == ["colors", "normals", "positions", "radii"]
    assert s["positions"].shape == (2000, 3) and s["positions"].dtype == np.float64
    assert s["normals"].shape == (2000, 3) and s["normals"].dtype == np.float64
    assert s["colors"].shape == (2000, 3) and s["colors"].dtype == np.float32
    assert s["radii"].shape == (2000,) and s["radii"].dtype == np.float64
    np.testing.assert_allclose(np.linalg.norm(s["normals"], axis=1), 1.0, atol=1e-6)
    # 8-bit on disk, c / 255 in memory, as the PLY reader does.
    np.testing.assert_array_equal(s["colors"], np.round(s["colors"] * 255).astype(np.float32) / np.float32(255))


def test_write_of_read_reproduces_the_file_byte_for_byte(blob_ply, tmp_path):
    s = surfelwave.read(blob_ply)
    surfelwave.write(tmp_path / "copy.ply", s)
    assert (tmp_path / "copy.ply").read_bytes() == blob_ply.read_bytes()
    again = surfelwave.read(tmp_path / "copy.ply")
    assert sorted(again) == sorted(s)
    for key in s:
        np.testing.assert_array_equal(again[key], s[key])


@pytest.mark.parametrize("encoding", ["binary", "binary_big_endian", "ascii"])
def test_round_trip_of_arrays_with_faces_and_typed_extras_is_exact(tmp_path, encoding):
    rng = np.random.default_rng(7)
    n = 50
    normals = rng.normal(size=(n, 3)).astype(np.float32).astype(np.float64)
    s = {
        "positions": rng.normal(size=(n, 3)),  # doubles: written as double, since float would lose bits
        "normals": normals,
        "colors": rng.integers(0, 256, size=(n, 3), dtype=np.uint8),  # uint8 in, c / 255 out
        "radii": rng.uniform(0.1, 1, size=n).astype(np.float32).astype(np.float64),
        "extra": {"label": rng.integers(-100, 100, size=n, dtype=np.int16),
                  "confidence": rng.uniform(size=n).astype(np.float32),
                  "weight": rng.uniform(size=n)},
        "faces": rng.integers(0, n, size=(20, 3)),
    }
    surfelwave.write(tmp_path / "x.ply", s, encoding=encoding)
    r = surfelwave.read(tmp_path / "x.ply")
    np.testing.assert_array_equal(r["positions"], s["positions"])
    np.testing.assert_array_equal(r["normals"], s["normals"])
    np.testing.assert_array_equal(np.round(r["colors"] * 255).astype(np.uint8), s["colors"])
    np.testing.assert_array_equal(r["radii"], s["radii"])
    np.testing.assert_array_equal(r["faces"], s["faces"])
    assert sorted(r["extra"]) == ["confidence", "label", "weight"]
    for name, values in s["extra"].items():
        assert r["extra"][name].dtype == values.dtype
        np.testing.assert_array_equal(r["extra"][name], values)
    surfelwave.write(tmp_path / "points.ply", s, faces=False)
    assert "faces" not in surfelwave.read(tmp_path / "points.ply")


def test_float_positions_stay_float_on_disk(tmp_path):
    p = np.arange(30, dtype=np.float32).reshape(10, 3) / 7
    surfelwave.write(tmp_path / "f.ply", {"positions": p})
    r = surfelwave.read(tmp_path / "f.ply")
    assert sorted(r) == ["positions"]
    np.testing.assert_array_equal(r["positions"], p.astype(np.float64))
    assert b"property float x" in (tmp_path / "f.ply").read_bytes()[:200]


def test_generate_matches_the_cli_up_to_the_ply_types(blob_ply):
    g = surfelwave.generate("blob", count=2000, seed=3, resolution=64)
    f = surfelwave.read(blob_ply)
    np.testing.assert_array_equal(g["positions"], f["positions"])
    np.testing.assert_array_equal(g["normals"].astype(np.float32), f["normals"])
    np.testing.assert_array_equal(g["radii"].astype(np.float32), f["radii"])
    np.testing.assert_array_equal(np.round(g["colors"] * 255), np.round(f["colors"] * 255))


def test_load_surfels_estimates_what_a_point_set_lacks(tmp_path, blob_ply):
    s = surfelwave.read(blob_ply)
    surfelwave.write(tmp_path / "bare.ply", {"positions": s["positions"]})
    loaded = surfelwave.load_surfels(tmp_path / "bare.ply")
    assert sorted(loaded) == ["normals", "positions", "radii"]
    assert "normals" not in surfelwave.read(tmp_path / "bare.ply")
    # The estimated normals of a closed surface point outward, like the generated ones.
    agreement = np.sum(loaded["normals"] * s["normals"], axis=1)
    assert np.mean(agreement > 0.9) > 0.95


def test_a_mesh_reads_with_faces(tmp_path):
    off = tmp_path / "tetra.off"
    off.write_text("OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n")
    m = surfelwave.read(off)
    np.testing.assert_array_equal(m["faces"], [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    assert m["faces"].dtype == np.int64
    s = surfelwave.load_surfels(off)
    assert "faces" not in s and s["normals"].shape == (4, 3) and s["radii"].shape == (4,)


def test_library_failures_raise_error_with_the_stable_code(tmp_path, blob_ply):
    with pytest.raises(surfelwave.Error) as e:
        surfelwave.read(tmp_path / "missing.ply")
    assert (e.value.code, e.value.code_name) == (100, "file_not_found")
    assert "missing.ply" in e.value.message
    assert str(e.value).startswith("error 100 (file_not_found): ")
    assert isinstance(e.value, RuntimeError)

    cut = tmp_path / "cut.ply"
    cut.write_bytes(blob_ply.read_bytes()[:-100])
    with pytest.raises(surfelwave.Error) as e:
        surfelwave.read(cut)
    assert e.value.code == surfelwave.ERROR_CODES["truncated"] == 202

    copy = pickle.loads(pickle.dumps(e.value))
    assert (type(copy), copy.code, copy.code_name, copy.message) == (surfelwave.Error, 202, "truncated", e.value.message)


def test_error_codes_are_the_library_s():
    assert surfelwave.ERROR_CODES["corrupt_stream"] == 500
    assert surfelwave.ERROR_CODES["not_genus_0"] == 401
    assert len(surfelwave.ERROR_CODES) == 20


def test_bad_arrays_raise_value_or_type_error(tmp_path):
    good = np.zeros((4, 3))
    path = tmp_path / "x.ply"
    cases = [
        ({"positions": np.zeros((4, 2))}, ValueError, r"positions: expected shape \(N, 3\), got \(4, 2\)"),
        ({"positions": np.zeros(12)}, ValueError, r"positions: expected shape \(N, 3\), got \(12,\)"),
        ({"positions": good, "normals": np.zeros((5, 3))}, ValueError, r"normals: expected shape \(4, 3\)"),
        ({"positions": good, "radii": np.ones((4, 1))}, ValueError, r"radii: expected shape \(4,\)"),
        ({"positions": good, "radii": -np.ones(4)}, ValueError, r"radii: entry 0 is negative"),
        ({"positions": good, "colors": np.full((4, 3), 2.0)}, ValueError, r"colors: float colours must lie in \[0, 1\]"),
        ({"positions": good, "colors": np.zeros((4, 3), dtype=np.int64)}, TypeError, r"colors: expected uint8"),
        ({"positions": np.array([[0, 0, np.nan]])}, ValueError, r"positions: row 0 is not finite"),
        ({"positions": np.array([["a", "b", "c"]])}, TypeError, r"positions: expected an array of real numbers"),
        ({"position": good}, ValueError, r"unknown key 'position'"),
        ({"normals": good}, ValueError, r"needs 'positions'"),
        ({"positions": good, "faces": np.array([[0, 1, 4]])}, ValueError, r"faces: face 0 names vertex 4 of 4"),
        ({"positions": good, "faces": np.zeros((2, 3))}, TypeError, r"faces: expected an integer array"),
        ({"positions": good, "extra": {"e": np.zeros(3)}}, ValueError, r"extra\['e'\]: expected shape \(4,\)"),
        (good, TypeError, r"expected a dict with 'positions'"),
    ]
    for surfels, kind, message in cases:
        with pytest.raises(kind, match=message):
            surfelwave.write(path, surfels)
    with pytest.raises(ValueError, match="encoding: expected one of 'binary', 'binary_big_endian', 'ascii'"):
        surfelwave.write(path, {"positions": good}, encoding="utf8")
