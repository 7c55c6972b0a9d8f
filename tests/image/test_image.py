"""The container image, built from this checkout by deploy/build-image.sh (ctest's image_build),
run with podman and checked through the image's own client (podman exec): health SERVING, a
prediction for examples/scene.json equal to the host binary's from a host server on the same
weights, a hot reload of a weights file mounted into the container, and SIGTERM -> exit 0
within the grace period. Needs root, podman, runc and debootstrap (scripts/install-deps.sh
installs them)."""
import os
import shlex
import shutil
import socket
import subprocess
import sys
import time

import pytest

SOURCE_DIR = os.environ["TRAJPRED_SOURCE_DIR"]
sys.path.insert(0, os.path.join(SOURCE_DIR, "tests", "harness"))
from child_server import trajpred_server  # noqa: E402

HOST_SERVER = os.environ["TRAJPRED_SERVER"]
HOST_CLIENT = os.environ["TRAJPRED_CLIENT"]
MODELS = os.path.join(SOURCE_DIR, "models")
TAG = os.environ["TRAJPRED_TEST_IMAGE"]
PODMAN = ["podman"] + shlex.split(os.environ.get("PODMAN_OPTS", "--storage-driver vfs --runtime runc"))
LIMITS = ["--ulimit", "nofile=1024:1024", "--ulimit", "nproc=1024:1024"]
GRACE_S = 5


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def podman(*args, timeout=120, check=True):
    return subprocess.run(PODMAN + list(args), capture_output=True, text=True, timeout=timeout,
                          check=check)


@pytest.fixture(scope="module")
def image():
    if os.geteuid() != 0 or not shutil.which("podman"):
        pytest.skip("needs root and podman (scripts/install-deps.sh installs podman)")
    assert podman("image", "exists", TAG, check=False).returncode == 0, (
        f"no image {TAG}: ctest's image_build (tests/image/build_image.sh) builds it")
    return TAG


@pytest.fixture
def container(image, tmp_path):
    """The image serving a weights directory mounted at /models, on the host's network."""
    models = tmp_path / "models"
    models.mkdir()
    shutil.copy(os.path.join(MODELS, "cnn_lstm_us101.safetensors"), models / "model.safetensors")
    port, metrics_port = free_port(), free_port()
    name = f"trajpred-test-{os.getpid()}-{port}"
    podman("run", "-d", "--name", name, "--network", "host", *LIMITS, "--read-only",
           "-v", f"{models}:/models:ro", image,
           f"--address=127.0.0.1:{port}", f"--metrics_address=127.0.0.1:{metrics_port}",
           "--model=cnn_lstm=/models/model.safetensors", "--reload_interval=200ms",
           f"--grace_period={GRACE_S}s")
    c = {"name": name, "port": port, "models": models}
    try:
        wait_for(lambda: exec_client(c, "health", check=False).returncode == 0, 60, c)
        yield c
    finally:
        podman("rm", "-f", name, check=False)


def exec_client(c, *args, check=True):
    return podman("exec", c["name"], "trajpred-client", *args, f"--target=127.0.0.1:{c['port']}",
                  check=check)


def wait_for(condition, seconds, c):
    deadline = time.monotonic() + seconds
    while not condition():
        if time.monotonic() > deadline:
            logs = podman("logs", c["name"], check=False)
            pytest.fail(f"timed out; container log:\n{logs.stdout}{logs.stderr}")
        time.sleep(0.2)


def test_runs_as_a_non_root_user_with_the_shipped_models(image):
    user = podman("image", "inspect", "--format", "{{.Config.User}}", image).stdout.strip()
    assert user and not user.startswith(("0", "root")), user
    listing = podman("run", "--rm", *LIMITS, "--entrypoint", "ls", image, "/opt/trajpred/models")
    assert "cnn_lstm_us101.safetensors" in listing.stdout


def test_health_and_a_prediction_equal_to_the_host_binary(container, tmp_path):
    assert "SERVING" in exec_client(container, "health").stdout
    scene = os.path.join(SOURCE_DIR, "examples", "scene.json")
    podman("cp", scene, f"{container['name']}:/tmp/scene.json", check=False)
    # --read-only: /tmp is a tmpfs podman mounts, so the copy lands there.
    in_image = exec_client(container, "predict", "--scene=/tmp/scene.json").stdout
    host = trajpred_server(HOST_SERVER, str(tmp_path), "--metrics_address=",
                           f"--model=cnn_lstm={container['models']}/model.safetensors")
    try:
        on_host = subprocess.run([HOST_CLIENT, "predict", f"--scene={scene}",
                                  f"--target={host.target}"], capture_output=True, text=True,
                                 timeout=60, check=True).stdout
    finally:
        host.stop()
    assert in_image and in_image == on_host


def test_hot_reload_of_a_mounted_weights_file(container):
    assert "cnn_lstm" in exec_client(container, "info").stdout
    staged = container["models"] / "model.safetensors.new"
    shutil.copy(os.path.join(MODELS, "vanilla_lstm_us101.safetensors"), staged)
    os.rename(staged, container["models"] / "model.safetensors")
    wait_for(lambda: "vanilla_lstm" in exec_client(container, "info", check=False).stdout, 30,
             container)


def test_sigterm_exits_zero_within_the_grace_period(container):
    started = time.monotonic()
    podman("kill", "--signal", "TERM", container["name"])
    code = podman("wait", container["name"], timeout=GRACE_S + 30).stdout.strip()
    elapsed = time.monotonic() - started
    assert code == "0", podman("logs", container["name"], check=False).stderr
    assert elapsed < GRACE_S + 10, f"took {elapsed:.1f} s"
