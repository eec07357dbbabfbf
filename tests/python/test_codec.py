"""compress / decompress / error from Python against the CLI on the same file and options."""
import math
import threading

import numpy as np
import pytest

import surfelwave

# Options of surfelwave.compress and the same as CLI flags.
OPTION_SETS = [
    ({"bytes": 600}, ["--bytes", 600]),
    ({"bpp": 1.5, "color": False, "frames": "xyz", "refs": 60, "trim_holes": False, "level_offset": -1},
     ["--bpp", 1.5, "--no-color", "--xyz-details", "--refs", 60, "--no-trim", "--level-offset", -1]),
    ({"bytes": 900, "frames": "local", "joint_color": True, "color_weight": 0.3},
     ["--bytes", 900, "--local-frames", "--joint-color", "--color-weight", 0.3]),
    ({"bytes": 800, "color_share": 0.4, "color_level_offset": 1, "snap_plane": 2.0},
     ["--bytes", 800, "--color-share", 0.4, "--color-level-offset", 1, "--snap-plane", 2.0]),
    ({"bytes": 700, "color_importance": 0.1, "map_quality": True}, ["--bytes", 700, "--color-importance", 0.1, "--map-quality"]),
    ({"bytes": 300, "color": False, "optimize": "d2"}, ["--bytes", 300, "--no-color", "--optimize", "d2"]),
    ({"bytes": 300, "color": False, "optimize": "e-rms", "fit_cells": False},
     ["--bytes", 300, "--no-color", "--optimize", "e-rms", "--no-cell-fit"]),
]

# Keys whose values are timings or process measures, not results.
UNTIMED = {"ms", "stages", "map_steps", "peak_rss_mb"}


def assert_reports_agree(python_report, cli_report):
    assert set(python_report) == set(cli_report) - {"peak_rss_mb"}
    for timed in ("stages", "map_steps"):
        if timed in cli_report:
            assert list(python_report[timed]) == list(cli_report[timed])
    for key in set(python_report) - UNTIMED:
        mine, theirs = python_report[key], cli_report[key]
        if isinstance(mine, float) or isinstance(theirs, float):
            assert mine == pytest.approx(theirs, rel=1e-9, abs=1e-12), key  # the CLI prints %.10g
        else:
            assert mine == theirs, key


@pytest.fixture(scope="module")
def blob(blob_ply):
    return surfelwave.read(blob_ply)


@pytest.fixture(scope="module")
def cli_stream(blob_ply, data_dir, cli):
    """The CLI's stream for the first option set, and its --json report."""
    out = data_dir / "blob-600.sfw"
    report = cli("compress", blob_ply, out, *OPTION_SETS[0][1], "--json", json_output=True)
    return out, report


def crushed_cap_map(positions):
    """The blob's radial projection with the cap within 3/4 radian of +z crushed to 1/20 of that
    angle (the C++ tests' crushedCapMap): the finer colour grid's new vertices there need snapping."""
    u = positions / np.linalg.norm(positions, axis=1, keepdims=True)
    theta, phi = np.arccos(np.clip(u[:, 2], -1.0, 1.0)), np.arctan2(u[:, 1], u[:, 0])
    crushed = np.where(theta < 0.75, 0.05 * theta, 0.05 * 0.75 + (theta - 0.75) * (math.pi - 0.05 * 0.75) / (math.pi - 0.75))
    return np.stack([np.sin(crushed) * np.cos(phi), np.sin(crushed) * np.sin(phi), np.cos(crushed)], axis=1)


def test_snap_plane_reaches_the_encoder(blob):
    # On the radial map the option set above snaps nothing; on a crushed map the wider reach snaps fewer.
    options = dict(bytes=800, color_share=0.4, color_level_offset=1, sphere=crushed_cap_map(blob["positions"]))
    _, near = surfelwave.compress(blob, snap_plane=0.5, **options)
    _, far = surfelwave.compress(blob, snap_plane=2.0, **options)
    assert near["snapped_vertices"] > far["snapped_vertices"]
    assert near["snap_mask_bytes"] > far["snap_mask_bytes"]


@pytest.mark.parametrize("options,flags", OPTION_SETS[1:], ids=["bpp-xyz-nocolor", "bytes-local-joint", "share-fine", "importance", "d2", "erms-nofit"])
def test_compress_is_byte_identical_to_the_cli(blob, blob_ply, tmp_path, cli, options, flags):
    out = tmp_path / "cli.sfw"
    cli_report = cli("compress", blob_ply, out, *flags, "--json", json_output=True)
    data, report = surfelwave.compress(blob, **options)
    assert isinstance(data, bytes)
    assert data == out.read_bytes()
    assert_reports_agree(report, cli_report)


def test_compress_of_arrays_or_of_a_dict_is_the_cli_stream(blob, cli_stream):
    out, cli_report = cli_stream
    data, report = surfelwave.compress(blob, bytes=600)
    assert data == out.read_bytes()
    assert_reports_agree(report, cli_report)
    assert len(data) <= 600 and report["bytes"] == len(data)
    keywords, _ = surfelwave.compress(positions=blob["positions"], normals=blob["normals"], colors=blob["colors"],
                                      radii=blob["radii"], bytes=600)
    assert keywords == data
    # 8-bit colours are read as c / 255, exactly as the PLY reader reads them.
    as_bytes = dict(blob, colors=np.round(blob["colors"] * 255).astype(np.uint8))
    assert surfelwave.compress(as_bytes, bytes=600)[0] == data


def test_the_map_quality_is_measured_only_on_request(blob, cli_stream):
    out, cli_report = cli_stream
    data, report = surfelwave.compress(blob, bytes=600, map_quality=True)
    assert data == out.read_bytes()
    assert cli_report["mapping_error_rms"] is None and cli_report["flipped_grid_fraction"] is None
    assert 0.0 < report["mapping_error_rms"] < 0.5 and report["flipped_grid_fraction"] == 0.0


def test_the_stream_does_not_depend_on_the_thread_count(blob, cli_stream):
    expected = cli_stream[0].read_bytes()
    assert surfelwave.compress(blob, bytes=600, threads=1)[0] == expected
    # Two Python threads at once (the GIL is released while the library works).
    results = [None, None]

    def work(i):
        results[i] = surfelwave.compress(blob, bytes=600, threads=1)[0]

    threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert results == [expected, expected]


def test_rates(blob):
    n = len(blob["positions"])
    data, report = surfelwave.compress(blob, bpp=1.0)
    assert len(data) <= math.floor(1.0 * n / 8) and report["bits_per_surfel"] == pytest.approx(8 * len(data) / n)
    small, _ = surfelwave.compress(blob, bytes=300)
    assert len(small) <= 300


def test_max_error_finds_a_file_that_meets_it(blob):
    data, report = surfelwave.compress(blob, max_error=0.01, frames="local")
    assert report["max_error_met"] and report["e_rms_dbb"] <= 0.01 and report["rate_search_steps"] > 0
    decoded, _ = surfelwave.decompress(data)
    assert surfelwave.error(blob, decoded)["e_rms_dbb"] == pytest.approx(report["e_rms_dbb"], rel=1e-12)


@pytest.mark.parametrize("max_bytes", [None, 250])
def test_decompress_gives_what_the_cli_writes(cli_stream, tmp_path, cli, max_bytes):
    sfw = cli_stream[0]
    limit = [] if max_bytes is None else ["--max-bytes", max_bytes]
    cli_report = cli("decompress", sfw, tmp_path / "cli.ply", "--mesh", tmp_path / "mesh.ply", *limit, "--json",
                     json_output=True)
    decoded, report = surfelwave.decompress(sfw.read_bytes(), max_bytes=max_bytes)
    assert_reports_agree(report, cli_report)
    assert report["truncated"] == (max_bytes is not None)

    # The same file, byte for byte, when written with the same (default) PLY options.
    surfelwave.write(tmp_path / "python.ply", decoded, faces=False)
    assert (tmp_path / "python.ply").read_bytes() == (tmp_path / "cli.ply").read_bytes()

    # The same arrays, up to the PLY's types (float normals and radii, 8-bit colour).
    theirs = surfelwave.read(tmp_path / "cli.ply")
    assert sorted(theirs) == ["colors", "normals", "positions", "radii"]
    n = report["surfels_out"]
    assert decoded["positions"].shape == (n, 3)
    np.testing.assert_array_equal(decoded["positions"], theirs["positions"])
    np.testing.assert_array_equal(decoded["normals"].astype(np.float32), theirs["normals"])
    np.testing.assert_array_equal(decoded["radii"].astype(np.float32), theirs["radii"])
    np.testing.assert_array_equal(np.round(decoded["colors"] * 255), np.round(theirs["colors"] * 255))
    mesh = surfelwave.read(tmp_path / "mesh.ply")
    np.testing.assert_array_equal(decoded["faces"], mesh["faces"])
    np.testing.assert_array_equal(mesh["positions"], decoded["positions"])
    assert decoded["faces"].shape[1] == 3 and decoded["faces"].max() < n


def test_a_prefix_decodes_to_a_coarser_surface(blob, cli_stream):
    data = cli_stream[0].read_bytes()
    full, full_report = surfelwave.decompress(data)
    prefix, prefix_report = surfelwave.decompress(data, max_bytes=len(data) // 3)
    assert not full_report["truncated"]  # (not "complete": a rate-limited stream ends inside a bit-plane)
    assert prefix_report["truncated"] and prefix_report["bytes_read"] == len(data) // 3
    assert not full_report["masks_cut"] and not prefix_report["masks_cut"]  # the blob sends no deferred mask
    assert prefix_report["planes_completed"] < full_report["planes_completed"]
    e_full, e_prefix = surfelwave.error(blob, full), surfelwave.error(blob, prefix)
    assert e_prefix["e_rms_dbb"] > e_full["e_rms_dbb"]
    assert e_prefix["d2_psnr"] < e_full["d2_psnr"]
    # Any object with the buffer protocol decodes the same.
    same, _ = surfelwave.decompress(memoryview(bytearray(data)), max_bytes=len(data) // 3)
    np.testing.assert_array_equal(same["positions"], prefix["positions"])


def test_decompress_to_a_finer_level(cli_stream):
    data = cli_stream[0].read_bytes()
    _, coded = surfelwave.decompress(data)
    finer, report = surfelwave.decompress(data, level=coded["coded_level"] + 1)
    assert report["level"] == coded["coded_level"] + 1
    assert len(finer["positions"]) > coded["surfels_out"]


def test_refining_a_geometry_file_reports_its_gap_vertices(blob, tmp_path, cli):
    # The blob's map crushes nothing: no new vertex spans a gap, and keep_gaps changes nothing.
    data, _ = surfelwave.compress(blob, bytes=500, color=False, level_offset=0)
    (tmp_path / "g.sfw").write_bytes(data)
    dropped, report = surfelwave.decompress(data, level=6)
    kept, kept_report = surfelwave.decompress(data, level=6, keep_gaps=True)
    assert report["gap_vertices"] == kept_report["gap_vertices"] == 0
    np.testing.assert_array_equal(dropped["positions"], kept["positions"])
    for flags in ([], ["--keep-gaps"]):
        cli_report = cli("decompress", tmp_path / "g.sfw", tmp_path / "g.ply", "--level", 6, *flags, "--json",
                         json_output=True)
        assert cli_report["gap_vertices"] == 0 and cli_report["surfels_out"] == len(dropped["positions"])


def test_decoded_splats_are_fitted_to_the_nearest_points_or_taken_from_the_mesh(cli_stream, tmp_path, cli):
    data = cli_stream[0].read_bytes()
    fitted, _ = surfelwave.decompress(data)
    meshed, _ = surfelwave.decompress(data, mesh_splats=True)
    np.testing.assert_array_equal(fitted["positions"], meshed["positions"])
    dots = (np.asarray(fitted["normals"]) * np.asarray(meshed["normals"])).sum(axis=1)
    assert dots.min() >= 0.0 and dots.mean() > 0.99  # the same side; on the smooth blob nearly the same
    # On the blob's even grid every longest edge / sqrt(3) is below the sixth neighbour's distance.
    np.testing.assert_array_equal(fitted["radii"], meshed["radii"])
    cli("decompress", cli_stream[0], tmp_path / "m.ply", "--mesh-splats")
    np.testing.assert_allclose(surfelwave.read(tmp_path / "m.ply")["normals"], meshed["normals"], atol=1e-6)


def test_the_refinement_hint_is_reported_and_can_be_refused(blob):
    hinted, report = surfelwave.compress(blob, bytes=400, color=False)
    plain, plain_report = surfelwave.compress(blob, bytes=400, color=False, refine_hint=False)
    assert plain_report["refine"] is False and len(hinted) == len(plain)
    _, plain_decode = surfelwave.decompress(plain)
    assert plain_decode["level"] == plain_report["level"]
    _, decode = surfelwave.decompress(hinted)
    assert decode["level"] == report["level"] + (1 if report["refine"] else 0)
    assert (hinted[9] & 128 != 0) == report["refine"]  # version 2.0: the flags are byte 9 (docs/FORMAT.md)


def test_damaged_streams_raise_error_with_the_right_code(cli_stream):
    data = bytearray(cli_stream[0].read_bytes())
    with pytest.raises(surfelwave.Error) as e:
        surfelwave.decompress(b"not a surfelwave stream")
    assert (e.value.code, e.value.code_name) == (200, "unknown_format")
    flipped = bytearray(data)
    flipped[len(data) // 2] ^= 0x10
    with pytest.raises(surfelwave.Error) as e:
        surfelwave.decompress(bytes(flipped))
    assert (e.value.code, e.value.code_name) == (500, "corrupt_stream")
    newer = bytearray(data)
    newer[4] = 3  # the format's major version (docs/FORMAT.md)
    with pytest.raises(surfelwave.Error) as e:
        surfelwave.decompress(bytes(newer))
    assert (e.value.code, e.value.code_name) == (501, "newer_version")


def test_the_surfel_limit_refuses_a_larger_grid_in_the_cli_and_python(cli_stream, tmp_path, cli):
    data = cli_stream[0].read_bytes()
    _, report = surfelwave.decompress(data)
    vertices = 10 * 4 ** report["level"] + 2
    _, limited = surfelwave.decompress(data, max_surfels=vertices)
    assert limited["surfels_out"] == report["surfels_out"]
    with pytest.raises(surfelwave.Error) as e:
        surfelwave.decompress(data, max_surfels=vertices - 1)
    assert (e.value.code, e.value.code_name) == (207, "count_too_large")
    assert f"has {vertices} vertices, over the limit of {vertices - 1} surfels" in str(e.value)
    with pytest.raises(ValueError):
        surfelwave.decompress(data, max_surfels=0)
    out = tmp_path / "limited.ply"
    with pytest.raises(AssertionError) as e:
        cli("decompress", cli_stream[0], out, "--max-surfels", vertices - 1)
    assert "failed (1)" in str(e.value) and "count_too_large" in str(e.value)
    assert f"over the limit of {vertices - 1} surfels" in str(e.value)
    assert not out.exists()


def test_compress_refuses_what_it_cannot_code(tmp_path):
    two = surfelwave.generate("two-spheres", count=1200, resolution=32)
    with pytest.raises(surfelwave.Error) as e:
        surfelwave.compress(two, bytes=500)
    assert (e.value.code, e.value.code_name) == (400, "disconnected")
    with pytest.raises(surfelwave.Error) as e:
        surfelwave.compress({"positions": np.random.default_rng(1).normal(size=(10, 3))})
    assert e.value.code_name == "invalid_argument" and "32 surfels" in e.value.message


def test_bad_compress_arguments(blob):
    with pytest.raises(ValueError, match="at most one of bpp=, bytes=, max_error="):
        surfelwave.compress(blob, bpp=1.0, bytes=100)
    with pytest.raises(ValueError, match="either a surfels dict or positions="):
        surfelwave.compress(blob, positions=blob["positions"])
    with pytest.raises(ValueError, match="frames: expected one of 'auto', 'local', 'xyz', got 'abc'"):
        surfelwave.compress(blob, frames="abc")
    with pytest.raises(ValueError, match="optimize: expected one of 'balanced', 'd2', 'e-rms', got 'psnr'"):
        surfelwave.compress(blob, optimize="psnr")
    with pytest.raises(ValueError, match="threads: must be at least 1"):
        surfelwave.compress(blob, threads=0)
    with pytest.raises(ValueError, match="snap_plane: must be positive"):
        surfelwave.compress(blob, snap_plane=0.0)
    with pytest.raises(TypeError):
        surfelwave.compress(blob, 100)  # the rate is keyword-only
    with pytest.raises(TypeError, match="data: expected bytes"):
        surfelwave.decompress(np.zeros(10, dtype=np.float64))


def test_error_agrees_with_the_cli(blob_ply, cli_stream, tmp_path, cli):
    cli("decompress", cli_stream[0], tmp_path / "dec.ply")
    cli_report = cli("error", blob_ply, tmp_path / "dec.ply", "--json", json_output=True)
    ref, test = surfelwave.read(blob_ply), surfelwave.read(tmp_path / "dec.ply")
    report = surfelwave.error(ref, test, per_point=True)
    per_point = report.pop("per_point")
    assert_reports_agree(report, cli_report)
    assert per_point.shape == (len(test["positions"]),)
    assert np.all(per_point >= 0) and per_point.max() < 0.1
    own = surfelwave.error(ref, test, own_normals=True)
    assert report["d2_normals"] == "transferred" and own["d2_normals"] == "own"
    assert own["d1_psnr"] == report["d1_psnr"] and own["e_rms_dbb"] == report["e_rms_dbb"]
    same = surfelwave.error(ref, ref)
    assert same["e_rms_dbb"] < 1e-5 and same["d1_psnr"] == pytest.approx(999.99)
    no_color = surfelwave.error(ref, {"positions": ref["positions"], "normals": ref["normals"]})
    assert no_color["y_psnr"] is None and no_color["yuv_psnr"] is None  # null in the CLI's JSON
