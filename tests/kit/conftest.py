"""Fixtures: real trajpred-server processes on 127.0.0.1 (ports chosen by the server) and the
paths ctest passes in the environment (TRAJPRED_SERVER, TRAJPRED_CLIENT, TRAJPRED_SOURCE_DIR,
TRAJPRED_SHARED_DATA_DIR; trajpred_client on PYTHONPATH)."""
import os
import subprocess
import time
import urllib.request

import pytest

SOURCE_DIR = os.environ.get("TRAJPRED_SOURCE_DIR",
                            os.path.dirname(os.path.dirname(os.path.dirname(__file__))))
MODELS = os.path.join(SOURCE_DIR, "models")
START_TIMEOUT_S = 30


def _required(name):
    value = os.environ.get(name)
    if not value:
        pytest.fail(f"{name} is not set (ctest sets it: run these tests with ctest -R kit_)")
    return value


class ServerProcess:
    """trajpred-server with the given flags; stop() drains it and checks it exits 0."""

    def __init__(self, work_dir, *flags):
        self.work_dir = work_dir
        port_file = os.path.join(work_dir, "ports")
        self.log_path = os.path.join(work_dir, "server.log")
        with open(self.log_path, "w") as log:
            self.process = subprocess.Popen(
                [_required("TRAJPRED_SERVER"), "--address=127.0.0.1:0",
                 "--metrics_address=127.0.0.1:0", f"--port_file={port_file}", *flags],
                stdout=log, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + START_TIMEOUT_S
        while not os.path.exists(port_file) or not open(port_file).read().endswith("\n"):
            if self.process.poll() is not None or time.monotonic() > deadline:
                self.process.kill()
                pytest.fail(f"trajpred-server did not start: {self.log()}")
            time.sleep(0.05)
        self.port, self.metrics_port = map(int, open(port_file).read().split())
        self.target = f"127.0.0.1:{self.port}"

    def log(self):
        with open(self.log_path) as f:
            return f.read()

    def metrics(self):
        """The /metrics exposition as {sample name with labels: value}."""
        url = f"http://127.0.0.1:{self.metrics_port}/metrics"
        with urllib.request.urlopen(url, timeout=10) as r:
            text = r.read().decode()
        samples = {}
        for line in text.splitlines():
            if line and not line.startswith("#"):
                key, value = line.rsplit(" ", 1)
                samples[key] = float(value)
        return samples

    def stop(self):
        self.process.terminate()
        try:
            rc = self.process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.process.kill()
            pytest.fail("trajpred-server did not drain within 30 s")
        assert rc == 0, f"trajpred-server exited {rc}: {self.log()}"


@pytest.fixture(scope="session")
def server(tmp_path_factory):
    """One server for the whole session: cnn_lstm (default) and vanilla_lstm."""
    s = ServerProcess(str(tmp_path_factory.mktemp("server")),
                      f"--model=cnn_lstm={MODELS}/cnn_lstm_us101.safetensors,"
                      f"vanilla_lstm={MODELS}/vanilla_lstm_us101.safetensors")
    yield s
    s.stop()


@pytest.fixture
def start_server(tmp_path):
    """Starts servers with other flags; stops them after the test."""
    started = []

    def start(*flags):
        work = tmp_path / f"server{len(started)}"
        work.mkdir()
        started.append(ServerProcess(str(work), *flags))
        return started[-1]

    yield start
    for s in started:
        s.stop()


@pytest.fixture
def client_binary():
    return _required("TRAJPRED_CLIENT")


@pytest.fixture
def ngsim_csv():
    data = os.environ.get("TRAJPRED_SHARED_DATA_DIR", os.path.join(SOURCE_DIR, "..", "shared",
                                                                   "data"))
    path = os.path.join(data, "ngsim", "us101-0750am-0805am-first65535.csv")
    if not os.path.exists(path):
        pytest.skip(f"the shared NGSIM chunk is absent ({path})")
    return path
