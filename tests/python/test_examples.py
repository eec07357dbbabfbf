"""The examples in examples/python run, and print what the library computes."""
import importlib.util
import os
import pathlib
import re
import subprocess

import pytest

import surfelwave

EXAMPLES = pathlib.Path(__file__).resolve().parents[2] / "examples" / "python"


def load_example(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_readme_example_prints_a_coarser_prefix_then_the_whole_stream(python_script):
    out = python_script(EXAMPLES / "readme_example.py")
    lines = re.findall(r"^ *(\d+) bytes: +(\d+) surfels, E_RMS ([\d.]+) d_bb, D2 PSNR ([\d.]+) dB$", out, re.M)
    assert len(lines) == 2, out
    (small, _, e_small, d2_small), (full, _, e_full, d2_full) = lines
    assert int(full) == 3000 * 2 // 8 and 0 < int(small) < int(full)
    assert float(e_small) > float(e_full) and float(d2_small) < float(d2_full)
    # The C++ example does the same through the C++ API and prints the same numbers, which the README shows.
    cpp = os.environ.get("SURFELWAVE_CPP_EXAMPLE")
    if cpp:
        assert subprocess.run([cpp], capture_output=True, text=True, check=True, timeout=120).stdout == out
    readme = (EXAMPLES.parents[1] / "README.md").read_text()
    shown = re.search(r"On the generated blob it prints\n\n```\n(.*?)```\n", readme, re.S)
    assert shown and shown.group(1) == out


def test_the_readme_example_reads_a_model(blob_ply, python_script):
    out = python_script(EXAMPLES / "readme_example.py", blob_ply)
    assert f"{2000 * 2 // 8:6d} bytes:" in out


def test_compress_model_decodes_prefixes_and_writes_them(tmp_path, python_script):
    out = python_script(EXAMPLES / "compress_model.py", "--count", 1500, "--bpp", 2, "--prefixes", 0.3, 1,
                     "--out", tmp_path)
    rows = re.findall(r"^ *(\d+) +([\d.]+) +(\d+) +([\d.]+) +([\d.]+) +([\d.]+) +([\d.]+)$", out, re.M)
    assert len(rows) == 2, out
    stream = (tmp_path / "blob.sfw").read_bytes()
    assert int(rows[1][0]) == len(stream) == 1500 * 2 // 8
    assert float(rows[0][3]) > float(rows[1][3])  # E_RMS of the prefix above that of the whole
    decoded, _ = surfelwave.decompress(stream)
    assert float(rows[1][3]) == pytest.approx(
        surfelwave.error(surfelwave.generate("blob", count=1500, resolution=96), decoded)["e_rms_dbb"], abs=1e-6)
    written = surfelwave.read(tmp_path / f"blob-{len(stream)}.ply")
    assert len(written["positions"]) == len(decoded["positions"]) and len(written["faces"]) == len(decoded["faces"])
    assert (tmp_path / f"blob-{len(stream)}.png").stat().st_size > 1000


def test_dask_batch_gives_the_single_process_streams(tmp_path, python_script):
    specs = ["generated:sphere", "generated:blob"]
    out = python_script(EXAMPLES / "dask_batch.py", *specs, "--count", 1200, "--bpp", 1.5, "--workers", 2,
                     "--out", tmp_path)
    assert re.search(r"^sphere +1200 +225 ", out, re.M) and re.search(r"^blob +1200 +225 ", out, re.M), out
    dask_batch = load_example("dask_batch")
    for spec in specs:
        single, _ = surfelwave.compress(dask_batch.load_model(spec, 1200), bpp=1.5)
        assert (tmp_path / f"{dask_batch.model_name(spec)}.sfw").read_bytes() == single
