"""deploy/kubernetes, with no cluster: every manifest checked against the Kubernetes API's
types (k8s_schema), names and ports that must agree do, the container's arguments start the
real server, its probes (the image's own client) pass against it and tell a missing model from
a dead process, a ConfigMap update (the kubelet's symlink swap) reaches the served model, and
the offline kubectl commands docs/DEPLOY.md gives work, and the StatefulSet variant
(deploy/kubernetes-sections) renders as the base with its replicas as a StatefulSet."""
import base64
import json
import os
import shutil
import subprocess
import time

import pytest
import yaml

import k8s_schema
import trajpred_client as tc
from server_fixtures import MODELS, SOURCE_DIR

BASE = os.path.join(SOURCE_DIR, "deploy", "kubernetes")
SECTIONS = os.path.join(SOURCE_DIR, "deploy", "kubernetes-sections")


def documents(directory=BASE):
    with open(os.path.join(directory, "kustomization.yaml")) as f:
        kustomization = yaml.safe_load(f)
    docs = []
    for name in kustomization["resources"]:
        with open(os.path.join(directory, name)) as f:
            docs += [(name, d) for d in yaml.safe_load_all(f) if d]
    return docs


def of_kind(kind):
    return [d for _, d in documents() if d["kind"] == kind]


def deployment():
    (d,) = of_kind("Deployment")
    return d


def server_container():
    (c,) = deployment()["spec"]["template"]["spec"]["containers"]
    return c


def flag(args, name):
    (value,) = [a.split("=", 1)[1] for a in args if a.startswith(f"--{name}=")]
    return value


def test_every_manifest_file_is_in_the_kustomization():
    listed = {name for name, _ in documents()}
    on_disk = {f for f in os.listdir(BASE) if f.endswith(".yaml") and f != "kustomization.yaml"}
    assert listed == on_disk


def test_manifests_match_the_kubernetes_api_types():
    for name, doc in documents():
        assert k8s_schema.check(doc, name) == []


def test_the_schema_check_catches_what_it_should():
    bad = yaml.safe_load(yaml.safe_dump(deployment()))
    bad["spec"]["replicas"] = "3"
    container = bad["spec"]["template"]["spec"]["containers"][0]
    container["imagePullPolicyy"] = "Always"
    container["ports"][0]["containerPort"] = "50051"
    errors = k8s_schema.check(bad)
    assert any("spec.replicas: expected int" in e for e in errors), errors
    assert any("imagePullPolicyy: no such field in V1Container" in e for e in errors), errors
    assert any("containerPort: expected int" in e for e in errors), errors
    del container["name"]
    container.pop("imagePullPolicyy")
    bad["spec"]["replicas"] = 3
    container["ports"][0]["containerPort"] = 50051
    assert any("`name`, must not be `None`" in e for e in k8s_schema.check(bad))


def test_names_ports_and_selectors_agree():
    pod = deployment()["spec"]["template"]
    labels = pod["metadata"]["labels"]
    assert deployment()["spec"]["selector"]["matchLabels"].items() <= labels.items()
    container = server_container()
    ports = {p["name"]: p["containerPort"] for p in container["ports"]}
    args = container["args"]
    assert flag(args, "address").rsplit(":", 1) == ["0.0.0.0", str(ports["grpc"])]
    assert flag(args, "metrics_address").rsplit(":", 1) == ["0.0.0.0", str(ports["metrics"])]
    assert pod["metadata"]["annotations"]["prometheus.io/port"] == str(ports["metrics"])

    services = {s["metadata"]["name"]: s for s in of_kind("Service")}
    assert services["trajpred-headless"]["spec"]["clusterIP"] == "None"
    for service in services.values():
        assert service["spec"]["selector"].items() <= labels.items()
        for p in service["spec"]["ports"]:
            assert p["targetPort"] in ports, p
    (budget,) = of_kind("PodDisruptionBudget")
    assert budget["spec"]["selector"]["matchLabels"].items() <= labels.items()
    (policy,) = of_kind("NetworkPolicy")
    assert policy["spec"]["podSelector"]["matchLabels"].items() <= labels.items()
    allowed = {p["port"] for rule in policy["spec"]["ingress"] for p in rule["ports"]}
    assert allowed == set(ports.values())
    (autoscaler,) = of_kind("HorizontalPodAutoscaler")
    target = autoscaler["spec"]["scaleTargetRef"]
    assert (target["kind"], target["name"]) == ("Deployment", deployment()["metadata"]["name"])

    # Probes ask this container's gRPC port; the model path is the mounted ConfigMap's key.
    for probe in ("startupProbe", "readinessProbe", "livenessProbe"):
        command = container[probe]["exec"]["command"]
        assert command[:2] == ["trajpred-client", "health"]
        assert flag(command, "target") == f"127.0.0.1:{ports['grpc']}"
    (mount,) = container["volumeMounts"]
    (volume,) = pod["spec"]["volumes"]
    assert mount["name"] == volume["name"]
    (item,) = volume["configMap"]["items"]
    model_path = flag(args, "model").split("=", 1)[1]
    assert model_path == os.path.join(mount["mountPath"], item["path"])
    # Room for the drain: --drain_delay + --grace_period fit the pod's termination grace.
    seconds = lambda d: float(d.rstrip("s"))
    assert (seconds(flag(args, "drain_delay")) + seconds(flag(args, "grace_period"))
            < pod["spec"]["terminationGracePeriodSeconds"])


def local_args(args, models_dir):
    """The container's arguments for a server on this machine: the mounted directory mapped to
    models_dir, the listeners to ports the test's fixture chooses."""
    mount = server_container()["volumeMounts"][0]["mountPath"]
    return [a.replace(mount, models_dir) for a in args
            if not a.startswith(("--address=", "--metrics_address="))]


def probe(container, name, target, client_binary):
    command = [client_binary] + [
        f"--target={target}" if a.startswith("--target=") else a
        for a in container[name]["exec"]["command"][1:]]
    return subprocess.run(command, capture_output=True, text=True, timeout=30)


def test_container_args_serve_and_every_probe_passes(tmp_path, start_server, client_binary):
    models = tmp_path / "models"
    models.mkdir()
    container = server_container()
    shutil.copy(served_weights(container), models / "model.safetensors")
    server = start_server(*local_args(container["args"], str(models)))
    for name in ("startupProbe", "readinessProbe", "livenessProbe"):
        result = probe(container, name, server.target, client_binary)
        assert result.returncode == 0, (name, result.stdout, result.stderr)
    with tc.Client(server.target) as client:
        assert client.model_info().architecture == flag(container["args"], "model").split("=")[0]


def test_a_missing_model_is_unready_but_alive(tmp_path, start_server, client_binary):
    container = server_container()
    server = start_server(*local_args(container["args"], str(tmp_path / "empty")))
    assert probe(container, "readinessProbe", server.target, client_binary).returncode != 0
    for name in ("startupProbe", "livenessProbe"):
        result = probe(container, name, server.target, client_binary)
        assert result.returncode == 0, (name, result.stdout, result.stderr)


def served_weights(container):
    """The shipped file the container's --model serves (its name is the file's architecture)."""
    name = flag(container["args"], "model").split("=", 1)[0]
    return os.path.join(MODELS, f"{name}_us101.safetensors")


def retagged(src, dst, note):
    """`src` with one more metadata entry: the same weights, other bytes, so another version."""
    with open(src, "rb") as f:
        data = f.read()
    size = int.from_bytes(data[:8], "little")
    header = json.loads(data[8:8 + size])
    header.setdefault("__metadata__", {})["deployment_note"] = note
    encoded = json.dumps(header).encode()
    encoded += b" " * (-len(encoded) % 8)
    with open(dst, "wb") as f:
        f.write(len(encoded).to_bytes(8, "little") + encoded + data[8 + size:])


def test_a_configmap_update_reaches_the_served_model(tmp_path, start_server):
    # The kubelet's layout: model.safetensors -> ..data/model.safetensors, ..data -> ..<ts>;
    # an update writes a new ..<ts> directory and renames a new ..data link over the old one.
    container = server_container()
    models = tmp_path / "models"
    first, second = models / "..2026_01", models / "..2026_02"
    first.mkdir(parents=True)
    second.mkdir()
    shutil.copy(served_weights(container), first / "model.safetensors")
    retagged(served_weights(container), second / "model.safetensors", "the second ConfigMap")
    os.symlink("..2026_01", models / "..data")
    os.symlink("..data/model.safetensors", models / "model.safetensors")
    server = start_server(*local_args(container["args"], str(models)))
    with tc.Client(server.target) as client:
        before = client.model_info().version
        os.symlink("..2026_02", models / "..data_tmp")
        os.rename(models / "..data_tmp", models / "..data")
        deadline = time.monotonic() + 20
        while client.model_info().version == before:
            assert time.monotonic() < deadline, "the swapped weights were not loaded in 20 s"
            time.sleep(0.1)


TLS_FLAGS = ["--tls_cert=/tls/tls.crt", "--tls_key=/tls/tls.key"]
TLS_PROBE_FLAGS = ["--tls_ca=/tls/ca.crt", "--tls_server_name=trajpred"]


def tls_patch():
    with open(os.path.join(BASE, "tls", "deployment-tls.yaml")) as f:
        patch = yaml.safe_load(f)
    (container,) = patch["spec"]["template"]["spec"]["containers"]
    return patch, container


def test_the_tls_component_is_the_base_plus_tls():
    patch, container = tls_patch()
    assert k8s_schema.check(patch, "tls/deployment-tls.yaml", partial=True) == []
    # A strategic merge replaces lists of strings whole: the patch repeats the base's.
    base = server_container()
    assert container["args"] == base["args"] + TLS_FLAGS
    for name in ("startupProbe", "readinessProbe", "livenessProbe"):
        assert container[name]["exec"]["command"] == (base[name]["exec"]["command"] +
                                                     TLS_PROBE_FLAGS)


def test_with_tls_on_the_probes_still_pass(tmp_path, start_server, client_binary):
    tls = tmp_path / "tls"
    tls.mkdir()
    subprocess.run(["openssl", "req", "-x509", "-newkey", "ec", "-pkeyopt",
                    "ec_paramgen_curve:prime256v1", "-nodes", "-days", "1", "-subj",
                    "/CN=trajpred", "-addext", "subjectAltName=DNS:trajpred",
                    "-keyout", str(tls / "tls.key"), "-out", str(tls / "tls.crt")],
                   check=True, capture_output=True, timeout=60)
    shutil.copy(tls / "tls.crt", tls / "ca.crt")
    models = tmp_path / "models"
    models.mkdir()
    shutil.copy(os.path.join(MODELS, "cnn_lstm_us101.safetensors"), models / "model.safetensors")
    _, container = tls_patch()
    args = [a.replace("/tls/", f"{tls}/") for a in local_args(container["args"], str(models))]
    server = start_server(*args)
    for name in ("startupProbe", "readinessProbe", "livenessProbe"):
        container[name]["exec"]["command"] = [
            a.replace("/tls/", f"{tls}/") for a in container[name]["exec"]["command"]]
        result = probe(container, name, server.target, client_binary)
        assert result.returncode == 0, (name, result.stdout, result.stderr)
    # The probes' TLS flags matter: without them the same call fails.
    plain = dict(container)
    plain["livenessProbe"] = {"exec": {"command": [
        a for a in container["livenessProbe"]["exec"]["command"] if not a.startswith("--tls")]}}
    assert probe(plain, "livenessProbe", server.target, client_binary).returncode != 0


# Client-side apply keeps the whole object in this annotation, which the API server bounds.
LAST_APPLIED = "kubectl.kubernetes.io/last-applied-configuration"
MAX_ANNOTATIONS_BYTES = 262144


def kubectl(*args, stdin=None):
    return subprocess.run(["kubectl", *args], input=stdin, check=True, capture_output=True,
                          text=True, timeout=120).stdout


@pytest.mark.skipif(shutil.which("kubectl") is None, reason="no kubectl")
def test_the_documented_offline_kubectl_commands_work():
    # `kubectl kustomize` renders exactly the resources the kustomization lists.
    rendered = [d for d in yaml.safe_load_all(kubectl("kustomize", BASE)) if d]
    assert sorted((d["kind"], d["metadata"]["name"]) for d in rendered) == sorted(
        (d["kind"], d["metadata"]["name"]) for _, d in documents())
    # The ConfigMap of the largest shipped weights: its data are the file, and client-side
    # apply's copy of it would exceed the annotation bound (docs/DEPLOY.md says why it uses
    # server-side apply or replace).
    largest = max((os.path.join(MODELS, f) for f in os.listdir(MODELS)), key=os.path.getsize)
    create = ["create", "configmap", "trajpred-model",
              f"--from-file=model.safetensors={largest}", "--dry-run=client", "-o", "yaml"]
    configmap = yaml.safe_load(kubectl(*create))
    with open(largest, "rb") as f:
        assert base64.b64decode(configmap["binaryData"]["model.safetensors"]) == f.read()
    saved = yaml.safe_load(kubectl(*create, "--save-config"))
    assert len(saved["metadata"]["annotations"][LAST_APPLIED]) > MAX_ANNOTATIONS_BYTES
    with open(os.path.join(SOURCE_DIR, "docs", "DEPLOY.md"), encoding="utf-8") as f:
        deploy_md = f.read()
    assert "| kubectl apply -f -" not in deploy_md
    assert "kubectl apply --server-side --force-conflicts -f -" in deploy_md


@pytest.mark.skipif(shutil.which("kubectl") is None, reason="no kubectl")
def test_the_statefulset_variant_is_the_base_with_stable_pods():
    base = [d for d in yaml.safe_load_all(kubectl("kustomize", BASE)) if d]
    variant = [d for d in yaml.safe_load_all(kubectl("kustomize", SECTIONS)) if d]
    kinds = lambda docs: sorted((d["kind"], d["metadata"]["name"]) for d in docs)
    # The Deployment becomes a StatefulSet; the autoscaler goes (the sections set the replicas).
    assert kinds(variant) == sorted(
        [k for k in kinds(base) if k[0] not in ("Deployment", "HorizontalPodAutoscaler")] +
        [("StatefulSet", "trajpred")])
    for doc in variant:
        assert k8s_schema.check(doc, doc["kind"]) == []
    (deployment_doc,) = [d for d in base if d["kind"] == "Deployment"]
    (stateful,) = [d for d in variant if d["kind"] == "StatefulSet"]
    # The same pod, so that both variants run the same container, probes and weights.
    assert stateful["spec"]["template"] == deployment_doc["spec"]["template"]
    assert stateful["spec"]["replicas"] == deployment_doc["spec"]["replicas"]
    labels = stateful["spec"]["template"]["metadata"]["labels"]
    assert stateful["spec"]["selector"]["matchLabels"].items() <= labels.items()
    # Pod N is trajpred-N.<serviceName>: the governing Service is the headless one, and selects
    # the pods.
    services = {d["metadata"]["name"]: d for d in variant if d["kind"] == "Service"}
    governing = services[stateful["spec"]["serviceName"]]
    assert governing["spec"]["clusterIP"] == "None"
    assert governing["spec"]["selector"].items() <= labels.items()
    for doc in variant:
        if doc["kind"] in ("PodDisruptionBudget",):
            assert doc["spec"]["selector"]["matchLabels"].items() <= labels.items()
