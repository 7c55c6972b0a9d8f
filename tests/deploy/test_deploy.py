"""The operator's files: the Grafana dashboard parses and its queries are valid PromQL, and every
metric the dashboard and the alert rules name exists on a live server's /metrics after some
traffic (and every trajpred metric the server exports is on the dashboard)."""
import json
import os
import re
import shutil
import subprocess

import numpy as np
import pytest
import yaml

import trajpred_client as tc
from example_traffic import example_scene, highway
from server_fixtures import SOURCE_DIR

DASHBOARD = os.path.join(SOURCE_DIR, "deploy", "grafana", "trajpred.json")
RULES = os.path.join(SOURCE_DIR, "deploy", "prometheus", "rules.yaml")
METRIC = re.compile(r"\btrajpred_[a-z_]+\b")
HISTOGRAM_SERIES = re.compile(r"_(bucket|sum|count)$")


def dashboard_exprs():
    with open(DASHBOARD) as f:
        dashboard = json.load(f)
    return [t["expr"] for p in dashboard["panels"] for t in p.get("targets", [])]


def rule_exprs():
    with open(RULES) as f:
        rules = yaml.safe_load(f)
    return [r["expr"] for g in rules["groups"] for r in g["rules"]]


def exported_names(server):
    """Sample names on /metrics after a call of every kind and a stream."""
    with tc.Client(server.target) as client:
        client.predict(example_scene())
        client.batch_predict(np.stack([example_scene()] * 3))
        client.model_info()
        client.list_models()
        list(client.stream(list(highway(5))))
    return {key.split("{")[0] for key in server.metrics()}


def test_dashboard_queries_are_promql(tmp_path):
    exprs = dashboard_exprs()
    assert len(exprs) >= 15
    promtool = os.environ.get("PROMTOOL") or shutil.which("promtool")
    if not promtool:
        pytest.skip("promtool is absent (Debian: prometheus)")
    # Grafana's variables replaced by values, each query checked as a recording rule.
    rules = {"groups": [{"name": "dashboard", "rules": [
        {"record": f"dashboard:q{i}",
         "expr": e.replace("$__rate_interval", "5m").replace("$job", ".+")}
        for i, e in enumerate(exprs)]}]}
    path = tmp_path / "dashboard_rules.yaml"
    path.write_text(yaml.safe_dump(rules))
    check = subprocess.run([promtool, "check", "rules", str(path)], capture_output=True,
                           text=True, timeout=60)
    assert check.returncode == 0, check.stdout + check.stderr


def test_every_named_metric_is_exported(server):
    exported = exported_names(server)
    for where, exprs in (("dashboard", dashboard_exprs()), ("rules", rule_exprs())):
        named = {m for e in exprs for m in METRIC.findall(e)}
        assert named, where
        missing = sorted(named - exported)
        assert not missing, f"{where} names metrics the server does not export: {missing}"


def test_every_exported_metric_is_on_the_dashboard(server):
    exported = {HISTOGRAM_SERIES.sub("", n) for n in exported_names(server)
                if n.startswith("trajpred_")}
    shown = {HISTOGRAM_SERIES.sub("", m) for e in dashboard_exprs() for m in METRIC.findall(e)}
    assert not sorted(exported - shown), f"not on the dashboard: {sorted(exported - shown)}"
