"""Shared fixtures: the built CLI, and small generated inputs written by it.

ctest (tests/CMakeLists.txt, test python_pytest) sets PYTHONPATH to the built module,
SURFELWAVE_CLI to the built CLI and SURFELWAVE_CPP_EXAMPLE to the built C++ example. By hand,
with a build directory `build`:
    PYTHONPATH=build/python SURFELWAVE_CLI=build/surfelwave /usr/bin/python3 -m pytest tests/python
Every input is generated; no test reads ../shared/data.
"""
import json
import os
import pathlib
import subprocess
import sys

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]


def cli_path():
    path = os.environ.get("SURFELWAVE_CLI", str(REPO / "build" / "surfelwave"))
    if not os.path.exists(path):
        pytest.fail(f"the surfelwave CLI is not at {path}; set SURFELWAVE_CLI")
    return path


def run_cli(*args, json_output=False):
    """Runs the CLI with `args`; returns its parsed --json output, else the completed process."""
    result = subprocess.run([cli_path(), *map(str, args)], capture_output=True, text=True, timeout=120)
    if result.returncode != 0:
        raise AssertionError(f"surfelwave {' '.join(map(str, args))} failed ({result.returncode}): {result.stderr}")
    return json.loads(result.stdout) if json_output else result


def run_python(script, *args, timeout=120):
    """Runs a Python file with this interpreter and the module on PYTHONPATH; returns its stdout."""
    result = subprocess.run([sys.executable, str(script), *map(str, args)], capture_output=True, text=True,
                            timeout=timeout, env=os.environ.copy())
    if result.returncode != 0:
        raise AssertionError(f"{script} failed ({result.returncode}):\n{result.stdout}\n{result.stderr}")
    return result.stdout


@pytest.fixture(scope="session")
def cli():
    return run_cli


@pytest.fixture(scope="session")
def python_script():
    return run_python


@pytest.fixture(scope="session")
def data_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("inputs")


@pytest.fixture(scope="session")
def blob_ply(data_dir):
    """2000 coloured surfels on the bumpy genus-0 blob, as `surfelwave generate` writes them."""
    path = data_dir / "blob.ply"
    run_cli("generate", "blob", path, "--count", 2000, "--seed", 3, "--resolution", 64)
    return path


@pytest.fixture(scope="session")
def sphere_ply(data_dir):
    """1500 surfels on the unit sphere."""
    path = data_dir / "sphere.ply"
    run_cli("generate", "sphere", path, "--count", 1500, "--seed", 2, "--resolution", 64)
    return path
