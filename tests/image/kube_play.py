"""deploy/kubernetes' Deployment run as a pod by `podman kube play`, with no cluster.

The manifests are rendered as docs/DEPLOY.md renders them (`kubectl kustomize`, the weights
ConfigMap from `kubectl create configmap --dry-run=client -o yaml`), through an overlay holding
only what podman needs changed (TRANSFORMS says why each one), and played with the image
deploy/build-image.sh builds from this checkout (ctest's image_build). Then, against the pod:
the startup and readiness probes' commands, run in the container with `podman exec` exactly as
the manifest states them, pass; podman's healthcheck made from the liveness probe reports
healthy; the host's trajpred-client predicts examples/scene.json through the pod's address and
gets the answer a host server on the same weights gives; /metrics counts the call; the mounted
ConfigMap holds the weights' bytes; the server process runs as uid/gid 10001 with no
capabilities, no_new_privs and a seccomp filter, under the memory and CPU limits, on a
read-only root filesystem; stopping the pod drains the server to exit 0. The pod, its ConfigMap
volume and the temporary directory are removed on every exit the test sees (SIGTERM and SIGINT
included); a run killed outright leaves them to the next, which replaces them.

Exits 77 (ctest's skip) without root, podman, catatonit (podman's pod infra process) or kubectl.
Environment: TRAJPRED_SOURCE_DIR, TRAJPRED_SERVER, TRAJPRED_CLIENT, TRAJPRED_TEST_IMAGE (the
image's tag); PODMAN_OPTS as for deploy/build-image.sh."""
import json
import os
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import urllib.request

import yaml

SOURCE_DIR = os.environ["TRAJPRED_SOURCE_DIR"]
sys.path.insert(0, os.path.join(SOURCE_DIR, "tests", "harness"))
from child_server import trajpred_server  # noqa: E402

HOST_SERVER = os.environ["TRAJPRED_SERVER"]
HOST_CLIENT = os.environ["TRAJPRED_CLIENT"]
BASE = os.path.join(SOURCE_DIR, "deploy", "kubernetes")
SCENE = os.path.join(SOURCE_DIR, "examples", "scene.json")
# The weights docs/DEPLOY.md puts in the ConfigMap.
WEIGHTS = os.path.join(SOURCE_DIR, "models", "cnn_lstm_sumo_finetuned_us101.safetensors")
TAG = os.environ["TRAJPRED_TEST_IMAGE"]
PODMAN = ["podman"] + shlex.split(
    os.environ.get("PODMAN_OPTS", "--storage-driver vfs --runtime runc"))
SKIP = 77
# The pod's names carry this prefix (kustomize's namePrefix), so that the test never replaces
# a pod or volume of someone's own `podman kube play` of the Deployment.
PREFIX = "kubeplay-"
# Podman's runtime refuses its default limits (the host's) on these machines, as for
# deploy/build-image.sh; `kube play` has no --ulimit, so they come from a containers.conf.
CONTAINERS_CONF = """[containers]
default_ulimits = ["nofile=1024:1024", "nproc=1024:1024"]
"""

# What the overlay changes, and why: everything else is the base as shipped.
TRANSFORMS = [
    ("images: trajpred-server -> " + TAG, "the image built from this checkout, not :latest"),
    ("replicas: 1", "one pod is what the checks need, and each takes a 2-CPU limit"),
    ("remove the container's ports",
     "podman 4.3 publishes every containerPort on the host's 0.0.0.0 (a cluster publishes "
     "none without hostPort), which would take the host's ports 50051 and 9464"),
    ("namePrefix: " + PREFIX, "names of the test's own, beside any pod of the user's"),
    ("the ConfigMap as a resource", "so the prefix renames it and the Deployment's reference"),
]


def podman(*args, timeout=120, check=True, text=True):
    result = subprocess.run(PODMAN + list(args), capture_output=True, text=text,
                            timeout=timeout)
    if check and result.returncode != 0:
        raise AssertionError(f"podman {' '.join(args)} exited {result.returncode}:\n"
                             f"{result.stdout}{result.stderr}")
    return result


def missing_prerequisite():
    if os.geteuid() != 0:
        return "needs root (podman's CNI bridge network and deploy/build-image.sh)"
    if not shutil.which("podman"):
        return "needs podman (scripts/install-deps.sh installs it)"
    # Podman runs it as each pod's infra process: without it `kube play` fails at start.
    if not (shutil.which("catatonit") or os.path.exists("/usr/libexec/podman/catatonit")):
        return "needs catatonit (scripts/install-deps.sh installs it)"
    if not shutil.which("kubectl"):
        return "needs kubectl (`kubectl kustomize` renders the manifests as docs/DEPLOY.md does)"
    return None


def render(work):
    """The manifests through the overlay, rendered by kubectl: the list of documents."""
    configmap = subprocess.run(
        ["kubectl", "create", "configmap", "trajpred-model",
         f"--from-file=model.safetensors={WEIGHTS}", "--dry-run=client", "-o", "yaml"],
        capture_output=True, text=True, timeout=120, check=True).stdout
    with open(os.path.join(work, "configmap.yaml"), "w") as f:
        f.write(configmap)
    name, tag = TAG.rsplit(":", 1)
    overlay = {
        "apiVersion": "kustomize.config.k8s.io/v1beta1",
        "kind": "Kustomization",
        # kustomize takes no absolute path to a base.
        "resources": [os.path.relpath(BASE, work), "configmap.yaml"],
        "namePrefix": PREFIX,
        "images": [{"name": "trajpred-server", "newName": name, "newTag": tag}],
        "replicas": [{"name": "trajpred", "count": 1}],
        "patches": [{
            "target": {"kind": "Deployment", "name": "trajpred"},
            "patch": json.dumps([{"op": "remove",
                                  "path": "/spec/template/spec/containers/0/ports"}])}],
    }
    with open(os.path.join(work, "kustomization.yaml"), "w") as f:
        yaml.safe_dump(overlay, f)
    rendered = subprocess.run(["kubectl", "kustomize", work], capture_output=True, text=True,
                              timeout=120, check=True).stdout
    with open(os.path.join(work, "rendered.yaml"), "w") as f:
        f.write(rendered)
    return [d for d in yaml.safe_load_all(rendered) if d]


def one(docs, kind):
    (doc,) = [d for d in docs if d["kind"] == kind]
    return doc


def exec_probe(container_name, probe):
    """The probe's command in the container, as the kubelet runs an exec probe: True on exit 0."""
    command = probe["exec"]["command"]
    # The kubelet's bound is timeoutSeconds; under this machine's load podman exec itself may
    # take longer, and no test asserts on timing, so the bound here only ends a hung call.
    result = podman("exec", container_name, *command, check=False,
                    timeout=probe.get("timeoutSeconds", 1) + 60)
    return result.returncode == 0, result.stdout + result.stderr


def wait_for_probe(container_name, probe, what):
    """Every periodSeconds until it passes, at most failureThreshold times (the kubelet's
    defaults 10 and 3 where the manifest sets none)."""
    attempts = probe.get("failureThreshold", 3)
    for attempt in range(attempts):
        ok, output = exec_probe(container_name, probe)
        if ok:
            print(f"{what} probe passed (attempt {attempt + 1}): {output.strip()}", flush=True)
            return
        time.sleep(probe.get("periodSeconds", 10))
    raise AssertionError(f"{what} probe failed {attempts} times, last: {output}")


def quantity(text):
    """A Kubernetes quantity of the forms the manifests use: 2, 500m, 512Mi, 1Gi."""
    for suffix, factor in (("m", 1e-3), ("Ki", 1 << 10), ("Mi", 1 << 20), ("Gi", 1 << 30)):
        if text.endswith(suffix):
            return float(text[:-len(suffix)]) * factor
    return float(text)


def status_fields(pid):
    with open(f"/proc/{pid}/status") as f:
        return dict(line.rstrip("\n").split(":\t", 1) for line in f if ":\t" in line)


def check_pod(docs):
    deployment = one(docs, "Deployment")
    pod_spec = deployment["spec"]["template"]["spec"]
    (spec,) = pod_spec["containers"]
    pod = f"{deployment['metadata']['name']}-pod-0"
    container = f"{pod}-{spec['name']}"

    wait_for_probe(container, spec["startupProbe"], "startup")
    wait_for_probe(container, spec["readinessProbe"], "readiness")
    # Podman turns the liveness probe into the container's healthcheck, which the systemd
    # timers it would schedule run on a host with systemd; here it is run once by hand.
    healthcheck = json.loads(podman("inspect", "--format", "{{json .Config.Healthcheck}}",
                                    container).stdout)
    assert " ".join(spec["livenessProbe"]["exec"]["command"]) in " ".join(healthcheck["Test"]), (
        healthcheck)
    podman("healthcheck", "run", container)
    health = podman("inspect", "--format", "{{.State.Health.Status}}", container).stdout.strip()
    assert health == "healthy", health
    print(f"liveness probe as podman's healthcheck: {health}", flush=True)

    # The pod's own address on the bridge network podman gives played pods, as a cluster's
    # pod IP.
    infra = podman("pod", "inspect", "--format", "{{.InfraContainerID}}", pod).stdout.strip()
    (ip,) = podman("inspect", "--format", "{{range .NetworkSettings.Networks}}{{.IPAddress}} "
                   "{{end}}", infra).stdout.split()
    args = spec["args"]
    grpc_port = next(a for a in args if a.startswith("--address=")).rsplit(":", 1)[1]
    metrics_port = next(a for a in args if a.startswith("--metrics_address=")).rsplit(":", 1)[1]
    target = f"{ip}:{grpc_port}"

    def client(*command, to=target):
        return subprocess.run([HOST_CLIENT, *command, f"--target={to}"], capture_output=True,
                              text=True, timeout=60, check=True).stdout

    in_pod = client("predict", f"--scene={SCENE}")
    with tempfile.TemporaryDirectory() as host_dir:
        host = trajpred_server(HOST_SERVER, host_dir, "--metrics_address=",
                               f"--model=cnn_lstm={WEIGHTS}")
        try:
            on_host = client("predict", f"--scene={SCENE}", to=host.target)
        finally:
            host.stop()
    assert in_pod and in_pod == on_host, (in_pod, on_host)
    print(f"Predict through {target} equals the host server's on the same weights", flush=True)
    with urllib.request.urlopen(f"http://{ip}:{metrics_port}/metrics", timeout=30) as r:
        metrics = r.read().decode()
    assert any(line.startswith("trajpred_requests_total{") and 'code="OK"' in line and
               float(line.rsplit(" ", 1)[1]) >= 1 for line in metrics.splitlines()), metrics

    (mount,) = spec["volumeMounts"]
    (volume,) = pod_spec["volumes"]
    (item,) = volume["configMap"]["items"]
    mounted = podman("exec", container, "cat", os.path.join(mount["mountPath"], item["path"]),
                     text=False).stdout
    with open(WEIGHTS, "rb") as f:
        assert mounted == f.read(), "the mounted ConfigMap does not hold the weights' bytes"

    # The securityContext, read from the kernel's view of the server process.
    pid = podman("inspect", "--format", "{{.State.Pid}}", container).stdout.strip()
    status = status_fields(pid)
    context = pod_spec["securityContext"]
    uid, gid = str(context["runAsUser"]), str(context["runAsGroup"])
    assert status["Uid"].split() == [uid] * 4, status["Uid"]
    assert status["Gid"].split() == [gid] * 4, status["Gid"]
    assert spec["securityContext"]["capabilities"]["drop"] == ["ALL"]
    for field in ("CapInh", "CapPrm", "CapEff", "CapBnd", "CapAmb"):
        assert int(status[field], 16) == 0, (field, status[field])
    assert spec["securityContext"]["allowPrivilegeEscalation"] is False
    assert status["NoNewPrivs"] == "1", status["NoNewPrivs"]
    assert status["Seccomp"] == "2", status["Seccomp"]  # a filter (RuntimeDefault)
    assert spec["securityContext"]["readOnlyRootFilesystem"] is True
    write = podman("exec", container, "touch", "/written-by-the-test", check=False)
    assert write.returncode != 0 and "Read-only file system" in write.stderr, write.stderr
    limits = spec["resources"]["limits"]
    memory, quota, period = map(int, podman(
        "inspect", "--format", "{{.HostConfig.Memory}} {{.HostConfig.CpuQuota}} "
        "{{.HostConfig.CpuPeriod}}", container).stdout.split())
    assert memory == quantity(limits["memory"]), (limits, memory)
    assert quota / period == quantity(limits["cpu"]), (limits, quota, period)
    print(f"server process: uid {uid} gid {gid}, no capabilities, no_new_privs, seccomp "
          f"filter, read-only /, memory limit {memory} bytes, CPU limit {quota / period:g}",
          flush=True)

    # Podman 4.3 does not take terminationGracePeriodSeconds (its stop timeout stays 10 s):
    # the manifest's grace is passed by hand.
    grace = pod_spec["terminationGracePeriodSeconds"]
    podman("pod", "stop", "--time", str(grace), pod, timeout=grace + 60)
    code = podman("inspect", "--format", "{{.State.ExitCode}}", container).stdout.strip()
    log = podman("logs", container, check=False)
    assert code == "0" and '"event":"drained"' in log.stdout + log.stderr, (code, log.stderr)
    print("pod stop: the server drained and exited 0", flush=True)


def pod_log(docs):
    deployment = one(docs, "Deployment")
    (spec,) = deployment["spec"]["template"]["spec"]["containers"]
    log = podman("logs", f"{deployment['metadata']['name']}-pod-0-{spec['name']}", check=False)
    return log.stdout + log.stderr


def main():
    reason = missing_prerequisite()
    if reason:
        print(f"SKIPPED: {reason}")
        return SKIP
    # ctest's timeout and ^C end the test with a signal: the cleanup below runs then too.
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda signum, frame: sys.exit(128 + signum))
    assert podman("image", "exists", TAG, check=False).returncode == 0, (
        f"no image {TAG}: ctest's image_build (tests/image/build_image.sh) builds it")
    work = tempfile.mkdtemp(prefix="trajpred-kube-")
    rendered = os.path.join(work, "rendered.yaml")
    volume = PREFIX + "trajpred-model"
    try:
        conf = os.path.join(work, "containers.conf")
        with open(conf, "w") as f:
            f.write(CONTAINERS_CONF)
        os.environ["CONTAINERS_CONF"] = conf
        docs = render(work)
        assert one(docs, "ConfigMap")["metadata"]["name"] == volume
        for change, why in TRANSFORMS:
            print(f"overlay: {change}: {why}")
        played = podman("kube", "play", "--replace", rendered, timeout=300, check=False)
        print(played.stdout, flush=True)
        assert played.returncode == 0, played.stderr
        try:
            check_pod(docs)
        except BaseException:
            print(f"pod log:\n{pod_log(docs)}", flush=True)
            raise
    finally:
        if os.path.exists(rendered):
            podman("kube", "down", rendered, check=False, timeout=300)
        podman("volume", "rm", "--force", volume, check=False)
        shutil.rmtree(work, ignore_errors=True)
    print("kube play: the Deployment ran as a pod and passed every check")
    return 0


if __name__ == "__main__":
    sys.exit(main())
