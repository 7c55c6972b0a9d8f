"""pytest fixtures of the suites that test against a live trajpred-server (tests/python_client,
tests/deploy; each conftest.py imports them): servers on 127.0.0.1 from child_server.py, and the
paths ctest passes in the environment (TRAJPRED_SERVER, TRAJPRED_CLIENT, TRAJPRED_SOURCE_DIR,
TRAJPRED_SHARED_DATA_DIR; trajpred_client on PYTHONPATH)."""
import os

import pytest

from child_server import StartError, trajpred_server

SOURCE_DIR = os.environ.get("TRAJPRED_SOURCE_DIR",
                            os.path.dirname(os.path.dirname(os.path.dirname(
                                os.path.abspath(__file__)))))
MODELS = os.path.join(SOURCE_DIR, "models")


def required_env(name):
    value = os.environ.get(name)
    if not value:
        pytest.fail(f"{name} is not set (ctest sets it: run these tests with ctest)")
    return value


def start(work_dir, *flags):
    """trajpred-server with `flags`; a server that does not start fails the test."""
    try:
        return trajpred_server(required_env("TRAJPRED_SERVER"), work_dir, *flags)
    except StartError as e:
        pytest.fail(str(e))


def stop(s):
    """Drains the server (unless the test killed it); it must exit 0 within the bound."""
    if s.killed:
        return
    try:
        code = s.stop()
    except TimeoutError as e:
        pytest.fail(str(e))
    assert code == 0, f"trajpred-server exited {code}: {s.log()}"


@pytest.fixture(scope="session")
def server(tmp_path_factory):
    """One server for the whole session: cnn_lstm (default) and vanilla_lstm."""
    s = start(str(tmp_path_factory.mktemp("server")),
              f"--model=cnn_lstm={MODELS}/cnn_lstm_us101.safetensors,"
              f"vanilla_lstm={MODELS}/vanilla_lstm_us101.safetensors")
    yield s
    stop(s)


@pytest.fixture
def start_server(tmp_path):
    """Starts servers with other flags; stops them after the test."""
    started = []

    def start_one(*flags):
        work = tmp_path / f"server{len(started)}"
        work.mkdir()
        started.append(start(str(work), *flags))
        return started[-1]

    yield start_one
    for s in started:
        stop(s)


@pytest.fixture
def client_binary():
    return required_env("TRAJPRED_CLIENT")


@pytest.fixture
def ngsim_csv():
    data = os.environ.get("TRAJPRED_SHARED_DATA_DIR", os.path.join(SOURCE_DIR, "..", "shared",
                                                                   "data"))
    path = os.path.join(data, "ngsim", "us101-0750am-0805am-first65535.csv")
    if not os.path.exists(path):
        pytest.skip(f"the shared NGSIM chunk is absent ({path})")
    return path
