"""A server process that announces its ports in a --port_file, for every Python test and bench
driver: trajpred-server (trajpred_server() adds free loopback ports), or any command that writes
"PORT [METRICS_PORT]" to the file its --port_file names once it serves (bench/python_server.py).
Its stdout and stderr go to a log file; stop() sends SIGTERM, the drain, and waits within a bound.

    server = trajpred_server(binary, work_dir, "--model=m=weights.safetensors")
    ... server.target, server.metrics() ...
    assert server.stop() == 0, server.log()
"""
import os
import signal
import subprocess
import time
import urllib.request

START_TIMEOUT_S = 30
STOP_TIMEOUT_S = 30


class StartError(RuntimeError):
    """The server exited at start or wrote no port file in time (the message ends with its log)."""


class ChildServer:
    """`command` plus --port_file=WORK_DIR/NAME.ports, run in `cwd`, its output in
    WORK_DIR/NAME.log; ready (the constructor returns) once the port file exists."""

    def __init__(self, command, work_dir, name="server", cwd=None,
                 start_timeout_s=START_TIMEOUT_S):
        port_file = os.path.join(work_dir, f"{name}.ports")
        if os.path.exists(port_file):
            os.remove(port_file)
        self.log_path = os.path.join(work_dir, f"{name}.log")
        self.name = name
        self.killed = False
        with open(self.log_path, "w") as log:
            self.process = subprocess.Popen([*command, f"--port_file={port_file}"], cwd=cwd,
                                            stdout=log, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + start_timeout_s
        # Both servers write the file through a rename: once it exists, it is whole.
        while not os.path.exists(port_file):
            if self.process.poll() is not None:
                raise StartError(f"{name} exited at start (code {self.process.returncode}): "
                                 f"{self.log()}")
            if time.monotonic() > deadline:
                self.process.kill()
                self.process.wait()
                raise StartError(f"{name} wrote no port file in {start_timeout_s} s: {self.log()}")
            time.sleep(0.05)
        with open(port_file) as f:
            ports = [int(p) for p in f.read().split()]
        self.port = ports[0]
        self.metrics_port = ports[1] if len(ports) > 1 else 0  # 0: no metrics listener
        self.target = f"127.0.0.1:{self.port}"

    @property
    def pid(self):
        return self.process.pid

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

    def kill(self):
        """SIGKILL, as a crash would, and reaps it: `killed` says the exit was ours."""
        self.killed = True
        self.process.kill()
        self.process.wait()

    def stop(self, timeout_s=STOP_TIMEOUT_S):
        """SIGTERM, then the exit code; TimeoutError (the process is killed) when it has not
        exited within timeout_s."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
        try:
            return self.process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
            raise TimeoutError(f"{self.name} did not exit within {timeout_s} s of SIGTERM: "
                               f"{self.log()}") from None


def trajpred_server(binary, work_dir, *flags, name="server", cwd=None,
                    start_timeout_s=START_TIMEOUT_S):
    """trajpred-server with its gRPC and metrics listeners on free ports of 127.0.0.1, then
    `flags` (a later --address or --metrics_address wins; --metrics_address= turns it off)."""
    return ChildServer([binary, "--address=127.0.0.1:0", "--metrics_address=127.0.0.1:0", *flags],
                       work_dir, name=name, cwd=cwd, start_timeout_s=start_timeout_s)
