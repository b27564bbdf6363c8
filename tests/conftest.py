"""Shared fixtures: where the real data lives, and small synthetic inputs.

Tests that need ../shared/data use the ``shared_data`` fixture (or the ``needs_shared`` mark) and skip
cleanly when it is absent, so a fresh clone without the data still passes.
"""

from __future__ import annotations

import fcntl
import os
from contextlib import contextmanager
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

# GNU readline, once imported by pytest, puts COLUMNS=80 and LINES=24 into the process's C environment
# (not into os.environ), so the workers that pytest-xdist starts find them in theirs: choreo's consoles,
# made when choreo.cli is imported, would then keep 80 columns whatever COLUMNS a test gives its command.
# A run's terminal size is no part of what the tests check: the same widths in a worker as without xdist.
for _name in ("COLUMNS", "LINES"):
    os.environ.pop(_name, None)
SHARED = Path(os.environ.get("CHOREO_SHARED", REPO.parent / "shared"))
DATA = SHARED / "data"

SKIP_REASON = f"the research data is absent ({DATA / 'coach-v1'}; set CHOREO_SHARED to the folder holding data/coach-v1)"
needs_shared = pytest.mark.skipif(not (DATA / "coach-v1" / "manifest.json").exists(), reason=SKIP_REASON)


@pytest.fixture(scope="session")
def shared_data() -> Path:
    if not (DATA / "coach-v1" / "manifest.json").exists():
        pytest.skip(SKIP_REASON)
    return DATA


@pytest.fixture(autouse=True, scope="session")
def _few_threads():
    # One thread: the models under test are tiny, and on a 2-core machine shared with other work,
    # a second intra-op thread mostly spins waiting for a busy core (measured: 10-30x slower steps).
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass


def _env_folder(tmp_path_factory, variable: str, name: str):
    """``variable`` pointed at a new folder of this run while the session lasts (for the commands it starts too)."""
    previous = os.environ.get(variable)
    os.environ[variable] = str(tmp_path_factory.mktemp(name))
    yield
    if previous is None:
        os.environ.pop(variable, None)
    else:
        os.environ[variable] = previous


@pytest.fixture(autouse=True, scope="session")
def _private_cache(tmp_path_factory):
    # choreo's cache (video poses, MediaPipe's task bundle) goes to a folder of this run, never the
    # user's ~/.cache/choreo.
    yield from _env_folder(tmp_path_factory, "CHOREO_CACHE_DIR", "choreo-cache")


@pytest.fixture(autouse=True, scope="session")
def _no_torch_cache_in_tmpdir(tmp_path_factory):
    # torch makes its compile cache folder, $TMPDIR/torchinductor_<user>, the first time something asks
    # where it is (the evaluation script's metrics do): in this run's folder instead, for this process and
    # the commands it starts, so that a run leaves nothing in $TMPDIR (issue 22 item 8).
    yield from _env_folder(tmp_path_factory, "TORCHINDUCTOR_CACHE_DIR", "torchinductor")


# ------------------------------------------------------------------------------ the run under pytest-xdist
# `python -m pytest` runs on two workers (pyproject's addopts: -n 2 --dist loadgroup). A module is one unit
# of work, so its module fixtures are made once; the modules that share the session's tiny style encoder
# are one unit, so it is trained once. The units start longest first (measured), so that no long module
# begins when the other worker has nothing left to do. (The hostile-input trial of test_faults measures each
# command's own peak memory through a wrapper process, whatever its worker ran before.)
_SHARED_UNITS = {"test_families": "two-style-encoder", "test_graph": "two-style-encoder"}
_LONGEST_FIRST = ["test_faults", "test_pose", "test_workflow", "two-style-encoder", "test_generate", "test_audio",
                  "test_live", "test_train", "test_shipped_model", "test_first_hour", "test_render", "test_tokens"]


# tests of files other work owns that must run alone too: the page counts the frames it draws in real time
# (>= 97 % of them; beside the other worker's test on a busy machine it drew 145 of 150)
_ALONE = {"tests/test_live_outputs.py::test_the_page_in_headless_chromium"}


def _unit(item) -> str:
    module = item.path.stem
    return _SHARED_UNITS.get(module, module)


def pytest_collection_modifyitems(config, items):
    if not os.environ.get("PYTEST_XDIST_WORKER"):
        return  # one process: the modules in their own order
    for item in items:
        item.add_marker(pytest.mark.xdist_group(_unit(item)))
        if item.nodeid in _ALONE:
            item.add_marker(pytest.mark.alone)
    rank = {unit: k for k, unit in enumerate(_LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(_unit(item), len(rank)))  # stable: each module keeps its order


@contextmanager
def _turn(item):
    """Under pytest-xdist, a test marked ``alone`` runs while no other worker runs a test (its setup and
    teardown included); the others run side by side. A reader-writer lock on two files of the run's folder
    (shared by its workers): every test passes the turnstile, then holds the room shared; an ``alone`` test
    holds the turnstile (so no test enters after it) until it has the room to itself."""
    if not os.environ.get("PYTEST_XDIST_WORKER"):
        yield
        return
    run = Path(item.config.getoption("basetemp")).parent  # a worker's is .../pytest-N/popen-gwK: pytest-N is the run's
    alone = item.get_closest_marker("alone") is not None
    with open(run / "tests.turnstile", "a") as turnstile, open(run / "tests.room", "a") as room:
        fcntl.flock(turnstile, fcntl.LOCK_EX)
        try:
            fcntl.flock(room, fcntl.LOCK_EX if alone else fcntl.LOCK_SH)
        finally:
            if not alone:
                fcntl.flock(turnstile, fcntl.LOCK_UN)
        try:
            yield
        finally:
            fcntl.flock(room, fcntl.LOCK_UN)
            if alone:
                fcntl.flock(turnstile, fcntl.LOCK_UN)


@pytest.hookimpl(wrapper=True)
def pytest_runtest_protocol(item, nextitem):
    with _turn(item):
        return (yield)


def has_mediapipe() -> bool:
    """Whether MediaPipe imports (requirements-video.txt): the video tests skip without it."""
    from choreo.errors import ChoreoError
    from choreo.pose import blazepose

    try:
        blazepose.import_mediapipe()
        return True
    except ChoreoError:
        return False


def fault_injection_module():
    """benchmarks/fault_injection.py as a module (its trials are the fault tests' bodies)."""
    import importlib.util
    import sys

    spec = importlib.util.spec_from_file_location("fault_injection", Path(__file__).resolve().parents[1] / "benchmarks" / "fault_injection.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["fault_injection"] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


# ------------------------------------------------------------------------------ a tiny motion graph
TWO_STYLES = {
    "popping": ["popping/motorica-popping-d01.npz", "popping/motorica-popping-d02.npz"],
    "waltz": ["waltz/dwm-waltz-01.npz", "waltz/dwm-waltz-01.mp3", "waltz/dwm-waltz-04.npz", "waltz/dwm-waltz-04.mp3"],
}


@pytest.fixture(scope="session")
def music_feature_cache(tmp_path_factory) -> Path:
    """One music-feature cache for the session's training data (``TrainingData(cache_dir=)``, ``train(cache_dir=)``):
    entries are keyed by the song file's content hash and the feature layout, so the same pack song
    (e.g. the waltz mp3s of TWO_STYLES) is analysed once, not once per fixture that loads it."""
    return tmp_path_factory.mktemp("music-features")


@pytest.fixture(scope="session")
def two_style_data(shared_data, tmp_path_factory, music_feature_cache):
    """Real pack clips of two styles (symlinked: nothing of the pack is copied), as TrainingData."""
    from choreo.data import DataConfig
    from choreo.data import TrainingData

    root = tmp_path_factory.mktemp("families")
    for style, files in TWO_STYLES.items():
        (root / style).mkdir()
        for rel in files:
            os.symlink(shared_data / "coach-v1" / rel, root / style / Path(rel).name)
    return TrainingData(root, DataConfig(yaw_degrees=(0.0,)), cache_dir=music_feature_cache)


@pytest.fixture(scope="session")
def tiny_encoder(two_style_data):
    from choreo.style_encoder import EncoderConfig, train_style_encoder

    return train_style_encoder(two_style_data, EncoderConfig.tiny(), steps=400, batch_size=16, seed=0)


@pytest.fixture(scope="session")
def tiny_graph(two_style_data, tiny_encoder, shared_data):
    from choreo.generators.graph import GraphConfig, GraphGenerator
    from choreo.generators.graph.build import manifest_terms

    terms = manifest_terms(shared_data / "coach-v1")  # the folder of symlinks has no manifest: the pack's terms
    return GraphGenerator.build(two_style_data, tiny_encoder, GraphConfig.tiny(), terms=terms)
