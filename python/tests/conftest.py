"""Fixtures of the lcollision Python tests (run by ctest -L python, or by hand:
PYTHONPATH=build/python LCOL_CLI=build/lcollision LCOL_TEST_MODEL_TOOL=build/python/lcol_py_test_model
/usr/bin/python3 -m pytest -q python/tests)."""

import os
import subprocess

import numpy as np
import pytest

import lcollision

HERE = os.path.dirname(os.path.abspath(__file__))
SHARED = os.environ.get("LCOL_SHARED_DATA", os.path.join(HERE, "..", "..", "..", "shared", "data"))


def _tool(var):
    path = os.environ.get(var)
    if not path:
        pytest.skip(f"{var} not set (run through ctest -L python)")
    if not os.path.exists(path):  # set by ctest: the build is incomplete
        pytest.fail(f"{var}={path} does not exist")
    return path


@pytest.fixture(scope="session")
def cli():
    """The lcollision command-line tool of the same build."""
    return _tool("LCOL_CLI")


@pytest.fixture(scope="session")
def scape_dir():
    d = os.path.join(SHARED, "scape")
    if not os.path.isdir(d):
        pytest.skip("real data ../shared/data/scape absent")
    return os.path.abspath(d)


@pytest.fixture(scope="session")
def scape(scape_dir):
    """(poses float64 [71, 2161, 3], faces [4318, 3], files)."""
    return lcollision.load_family(scape_dir)


@pytest.fixture(scope="session")
def scape_detector(scape):
    poses, faces, _ = scape
    return lcollision.SelfCollisionDetector(faces, poses[0])


@pytest.fixture(scope="session")
def model(tmp_path_factory):
    """A tiny tube pose space + softplus detector (lcol_py_test_model): (model_dir, detector
    path, starts float32 [S, L]: box codes the classifier calls colliding that truly collide)."""
    tool = _tool("LCOL_TEST_MODEL_TOOL")
    out = str(tmp_path_factory.mktemp("model"))
    r = subprocess.run([tool, out], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    print(r.stdout)
    starts = np.loadtxt(os.path.join(out, "starts.txt"), dtype=np.float32, ndmin=2)
    return out, os.path.join(out, "detector.pt"), starts


@pytest.fixture(scope="session")
def space(model):
    return lcollision.PoseSpace(model[0])


@pytest.fixture(scope="session")
def net(model):
    return lcollision.Detector(model[1])
