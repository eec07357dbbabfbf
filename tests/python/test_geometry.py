"""geodesic_distances / geodesic_path / map_to_sphere / render, against analytic answers and the CLI."""
import numpy as np
import pytest

import surfelwave


@pytest.fixture(scope="module")
def sphere(sphere_ply):
    return surfelwave.read(sphere_ply)


def great_circle(positions, i):
    unit = positions / np.linalg.norm(positions, axis=1, keepdims=True)
    return np.arccos(np.clip(unit @ unit[i], -1.0, 1.0))


def test_geodesics_on_the_unit_sphere(sphere):
    p = sphere["positions"]
    source = 0
    antipode = int(np.argmin(p @ p[source]))
    d = surfelwave.geodesic_distances(sphere, source)
    assert d.shape == (len(p),) and d.dtype == np.float64
    assert d[source] == 0.0
    back = surfelwave.geodesic_distances(sphere, antipode)
    assert back[source] == pytest.approx(d[antipode], rel=1e-9)  # Dijkstra on an undirected graph
    # Both the graph and the refined distances follow the great circles to within a per cent or two.
    exact = great_circle(p, source)
    far = exact > 0.5
    assert np.all(d[far] >= exact[far] * 0.99)
    assert np.median(np.abs(d[far] / exact[far] - 1)) < 0.01
    refined = surfelwave.geodesic_distances(sphere, source, refine=True)
    assert refined[source] == 0.0
    assert np.median(np.abs(refined[far] / exact[far] - 1)) < 0.01
    assert np.max(np.abs(refined[far] / exact[far] - 1)) < 0.03


def test_geodesics_agree_with_the_cli(sphere_ply, sphere, tmp_path, cli):
    report = cli("geodesic", sphere_ply, "--source", 5, "--target", 77, "--out", tmp_path / "g.ply", "--json",
                 json_output=True)
    d = surfelwave.geodesic_distances(sphere, 5)
    written = surfelwave.read(tmp_path / "g.ply")["extra"]["geodesic"]
    np.testing.assert_array_equal(d.astype(np.float32), written)
    points, length = surfelwave.geodesic_path(sphere, 5, 77)
    assert length == pytest.approx(report["path_length"], rel=1e-9)
    assert len(points) == report["path_points"]


def test_a_path_runs_from_source_to_target(sphere):
    p = sphere["positions"]
    target = int(np.argmin(p @ p[3]))
    points, length = surfelwave.geodesic_path(sphere, 3, target)
    assert points.shape[1] == 3 and len(points) > 2
    np.testing.assert_array_equal(points[0], p[3])
    np.testing.assert_array_equal(points[-1], p[target])
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1).sum()
    assert steps == pytest.approx(length, rel=1e-9)
    assert length == pytest.approx(surfelwave.geodesic_distances(sphere, 3)[target], rel=1e-9)
    straight, straight_length = surfelwave.geodesic_path(sphere, 3, target, refine=True)
    exact = great_circle(p, 3)[target]
    assert exact * 0.98 < straight_length <= length
    np.testing.assert_array_equal(straight[[0, -1]], p[[3, target]])


def test_geodesic_arguments(sphere):
    with pytest.raises(IndexError, match=r"source: surfel index 1500 out of range \(0..1499\)"):
        surfelwave.geodesic_distances(sphere, 1500)
    with pytest.raises(IndexError, match="target"):
        surfelwave.geodesic_path(sphere, 0, -1)
    two = surfelwave.generate("two-spheres", count=400, resolution=24)
    with pytest.warns(UserWarning, match="2 components"):
        d = surfelwave.geodesic_distances(two, 0)
    assert np.all(np.isfinite(d))
    with pytest.raises(surfelwave.Error) as e:
        surfelwave.geodesic_distances(two, 0, strict=True)
    assert e.value.code_name == "disconnected"


def test_a_map_to_the_sphere_is_the_one_compress_makes(sphere_ply, sphere, tmp_path, cli):
    u, report = surfelwave.map_to_sphere(sphere)
    assert u.shape == (1500, 3)
    np.testing.assert_allclose(np.linalg.norm(u, axis=1), 1.0, atol=1e-9)
    cli_report = cli("map", sphere_ply, "--out", tmp_path / "m.ply", "--json", json_output=True)
    assert set(report) - {"mapping_error"} == set(cli_report)
    assert list(report["stress"]) == list(cli_report["stress"])
    assert [s["step"] for s in report["fold_free_steps"]] == [s["step"] for s in cli_report["fold_free_steps"]]
    assert [s["newton_steps"] for s in report["fold_free_steps"]] == [s["newton_steps"] for s in cli_report["fold_free_steps"]]
    assert list(report["steps"]) == list(cli_report["steps"]) == ["graph", "topology", "references", "spherical MDS", "fold-free map", "smoothing", "measures"]
    assert report["topology"]["genus"] == 0 and report["topology"]["coverage"] > 0.99
    for key, value in report["topology"].items():
        assert value == pytest.approx(cli_report["topology"][key], rel=1e-9), key
    for key in ("refs", "mapping_error_rms", "folded_fraction", "scale", "coverage"):
        assert report[key] == pytest.approx(cli_report[key], rel=1e-9, abs=1e-12), key
    mapped = surfelwave.read(tmp_path / "m.ply")["extra"]
    np.testing.assert_array_equal(u.astype(np.float32), np.stack([mapped["u_x"], mapped["u_y"], mapped["u_z"]], 1))
    assert report["mapping_error"].shape == (1500,)
    assert report["mapping_error_rms"] < 0.1 and report["folded_fraction"] == 0.0
    # A sphere maps to itself up to a rotation: arcs between surfels are kept.
    p = sphere["positions"] / np.linalg.norm(sphere["positions"], axis=1, keepdims=True)
    pairs = np.random.default_rng(0).integers(0, 1500, size=(200, 2))
    arcs_before = np.arccos(np.clip(np.sum(p[pairs[:, 0]] * p[pairs[:, 1]], 1), -1, 1))
    arcs_after = np.arccos(np.clip(np.sum(u[pairs[:, 0]] * u[pairs[:, 1]], 1), -1, 1))
    assert np.median(np.abs(arcs_after - arcs_before)) < 0.05
    # compress makes the same map with its default options, so reusing this one changes nothing.
    assert surfelwave.compress(sphere, bytes=400, sphere=u)[0] == surfelwave.compress(sphere, bytes=400)[0]


def test_refit_scale_is_the_cli_s_flag(sphere_ply, sphere, tmp_path, cli):
    u, report = surfelwave.map_to_sphere(sphere, refit_scale=True)
    cli_report = cli("map", sphere_ply, "--out", tmp_path / "m.ply", "--refit-scale", "--json", json_output=True)
    assert report["scale"] == pytest.approx(cli_report["scale"], rel=1e-9)
    assert report["mapping_error_rms"] == pytest.approx(cli_report["mapping_error_rms"], rel=1e-9)
    mapped = surfelwave.read(tmp_path / "m.ply")["extra"]
    np.testing.assert_array_equal(u.astype(np.float32), np.stack([mapped["u_x"], mapped["u_y"], mapped["u_z"]], 1))
    # On a sphere the fitted scale is already right: the refit keeps it within its 1 %.
    plain = surfelwave.map_to_sphere(sphere)[1]
    assert report["scale"] == pytest.approx(plain["scale"], rel=0.01)
    assert report["mapping_error_rms"] < 0.1 and report["folded_fraction"] == 0.0


def test_render_gives_the_cli_s_image(sphere_ply, sphere, tmp_path, cli):
    cli("render", sphere_ply, tmp_path / "cli.png", "--size", "64x48", "--view", "10,40")
    image = surfelwave.render(sphere, tmp_path / "python.png", size=(64, 48), view=(10, 40))
    assert image.shape == (48, 64, 3) and image.dtype == np.uint8
    assert (tmp_path / "python.png").read_bytes() == (tmp_path / "cli.png").read_bytes()
    assert np.all(image[0, 0] == 255) and np.any(image[24, 32] < 255)  # white background, the sphere in the middle
    coloured = surfelwave.render(dict(sphere, extra={"height": sphere["positions"][:, 1]}), size=(32, 32),
                                 color="attr", attribute="height", legend=False)
    assert coloured.shape == (32, 32, 3)
    with pytest.raises(surfelwave.Error) as e:
        surfelwave.render({"positions": sphere["positions"]}, color="color")
    assert e.value.code_name == "invalid_argument"
