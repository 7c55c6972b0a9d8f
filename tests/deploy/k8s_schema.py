"""Offline schema check of Kubernetes manifests against the API's own types.

The types are python3-kubernetes' model classes (Debian 12: client 22.6, the Kubernetes 1.22
API), generated from the API's OpenAPI document: every field a manifest sets must exist on its
type (a misspelt or misplaced field is an error, not silently dropped as `kubectl apply` would
with validation off), have the type's value kind (object, list, map, string, integer, boolean),
and every field the API requires must be present (the model classes refuse a missing one).
What it does not know: fields newer than 1.22 (so the manifests use none), and rules the API
server checks beyond types (e.g. that a selector matches the template's labels: the semantic
tests check those)."""
import re

from kubernetes import client
from kubernetes.client import models

# autoscaling/v2 (GA in Kubernetes 1.23) is not in the 1.22 client; its HorizontalPodAutoscaler
# has the same fields as v2beta2's, which the manifests are checked against.
KINDS = {
    ("apps/v1", "Deployment"): "V1Deployment",
    ("apps/v1", "StatefulSet"): "V1StatefulSet",
    ("v1", "Service"): "V1Service",
    ("v1", "ConfigMap"): "V1ConfigMap",
    ("v1", "Secret"): "V1Secret",
    ("policy/v1", "PodDisruptionBudget"): "V1PodDisruptionBudget",
    ("autoscaling/v2", "HorizontalPodAutoscaler"): "V2beta2HorizontalPodAutoscaler",
    ("networking.k8s.io/v1", "NetworkPolicy"): "V1NetworkPolicy",
}
_LIST = re.compile(r"^list\[(.*)\]$")
_DICT = re.compile(r"^dict\(([^,]*), (.*)\)$")


def _check(value, type_name, path, errors):
    if value is None:
        return
    m = _LIST.match(type_name)
    if m:
        if not isinstance(value, list):
            errors.append(f"{path}: expected a list, got {type(value).__name__}")
            return
        for i, item in enumerate(value):
            _check(item, m.group(1), f"{path}[{i}]", errors)
        return
    m = _DICT.match(type_name)
    if m:
        if not isinstance(value, dict):
            errors.append(f"{path}: expected a map, got {type(value).__name__}")
            return
        for k, v in value.items():
            _check(v, m.group(2), f"{path}.{k}", errors)
        return
    if type_name == "object":  # IntOrString, Quantity and the like
        if not isinstance(value, (str, int, float)):
            errors.append(f"{path}: expected a string or number, got {type(value).__name__}")
        return
    primitive = {"str": str, "int": int, "bool": bool, "float": (int, float),
                 "datetime": str, "date": str}
    if type_name in primitive:
        expected = primitive[type_name]
        if not isinstance(value, expected) or (type_name == "int" and isinstance(value, bool)):
            errors.append(f"{path}: expected {type_name}, got {value!r}")
        return
    cls = getattr(models, type_name)
    if not isinstance(value, dict):
        errors.append(f"{path}: expected a {type_name} object, got {type(value).__name__}")
        return
    by_json_name = {json: attr for attr, json in cls.attribute_map.items()}
    for key, item in value.items():
        if key not in by_json_name:
            errors.append(f"{path}.{key}: no such field in {type_name}")
            continue
        _check(item, cls.openapi_types[by_json_name[key]], f"{path}.{key}", errors)


def _build(value, type_name, configuration):
    """The model object, whose constructor refuses a missing required field (ValueError)."""
    m = _LIST.match(type_name)
    if m:
        return [_build(v, m.group(1), configuration) for v in value]
    m = _DICT.match(type_name)
    if m:
        return {k: _build(v, m.group(2), configuration) for k, v in value.items()}
    if not hasattr(models, type_name) or not isinstance(value, dict):
        return value
    cls = getattr(models, type_name)
    by_json_name = {json: attr for attr, json in cls.attribute_map.items()}
    kwargs = {by_json_name[k]: _build(v, cls.openapi_types[by_json_name[k]], configuration)
              for k, v in value.items() if k in by_json_name}
    return cls(local_vars_configuration=configuration, **kwargs)


def check(document, where="manifest", partial=False):
    """Errors (strings naming the field path) of one manifest document; empty when it is valid.
    partial: a patch, whose required fields may be elsewhere (types and names only)."""
    key = (document.get("apiVersion"), document.get("kind"))
    if key not in KINDS:
        return [f"{where}: apiVersion/kind {key} is not one this check knows"]
    type_name = KINDS[key]
    errors = []
    _check(document, type_name, f"{where}:{key[1]}", errors)
    if not errors and not partial:
        configuration = client.Configuration()
        configuration.client_side_validation = True
        try:
            _build(document, type_name, configuration)
        except ValueError as e:
            errors.append(f"{where}:{key[1]}: {e}")
    return errors
