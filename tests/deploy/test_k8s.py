"""Kubernetes manifests: schema (kubernetes-validate 1.30 --strict), yamllint, kustomize render, and the
invariants the server relies on (probe names, ports, securityContext, drain timing, config keys)."""

from __future__ import annotations

import shutil
from dataclasses import fields
from pathlib import Path

import pytest
import yaml

from service import server
from service.config import ENV_PREFIX, ServiceConfig
from tests.deploy.conftest import DEPLOY, REPO, run

K8S = DEPLOY / "k8s"
OVERLAY = DEPLOY / "overlays" / "queue-depth-hpa"


def manifests() -> list[Path]:
    return sorted(p for p in K8S.glob("*.yaml") if p.name != "kustomization.yaml")


def load(name: str) -> dict:
    return yaml.safe_load((K8S / name).read_text())


def render(tool, path: Path, tmp_path: Path) -> list[dict]:  # noqa: ANN001
    """kubectl kustomize if available, else the listed resources (each must exist and parse)."""
    kubectl = shutil.which("kubectl")
    if kubectl:
        proc = run([kubectl, "kustomize", str(path)])
        assert proc.returncode == 0, proc.stderr
        text = proc.stdout
    else:
        kust = yaml.safe_load((path / "kustomization.yaml").read_text())
        text = "\n---\n".join((path / r).read_text() for r in kust["resources"])
    out = tmp_path / f"{path.name}-rendered.yaml"
    out.write_text(text)
    proc = run([tool("kubernetes-validate"), "-k", "1.30.0", "--strict", str(out)])
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return [d for d in yaml.safe_load_all(text) if d]


def test_every_manifest_validates_strict(tool) -> None:  # noqa: ANN001
    files = [str(p) for p in manifests()]
    proc = run([tool("kubernetes-validate"), "-k", "1.30.0", "--strict", *files])
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.count("passed") == len(files), proc.stdout


def test_yamllint(tool) -> None:  # noqa: ANN001
    proc = run([tool("yamllint"), "-s", "-c", str(DEPLOY / "yamllint.yaml"), str(DEPLOY)])
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_kustomization_renders_every_resource(tool, tmp_path: Path) -> None:  # noqa: ANN001
    listed = yaml.safe_load((K8S / "kustomization.yaml").read_text())["resources"]
    assert sorted(listed) == sorted(p.name for p in manifests())  # nothing unlisted, nothing missing
    kinds = sorted(d["kind"] for d in render(tool, K8S, tmp_path))
    assert kinds == sorted(
        [
            "ConfigMap",
            "Deployment",
            "HorizontalPodAutoscaler",
            "NetworkPolicy",
            "PodDisruptionBudget",
            "Service",
            "Service",
            "Service",
            "ServiceAccount",
        ]
    )


def test_queue_depth_overlay_adds_a_pods_metric(tool, tmp_path: Path) -> None:  # noqa: ANN001
    if not shutil.which("kubectl"):
        pytest.fail("kubectl is needed to render the patch overlay")
    (hpa,) = [d for d in render(tool, OVERLAY, tmp_path) if d["kind"] == "HorizontalPodAutoscaler"]
    types = [m["type"] for m in hpa["spec"]["metrics"]]
    assert types == ["Resource", "Pods"]
    assert hpa["spec"]["metrics"][1]["pods"]["metric"]["name"] == "srefiner_queue_depth"


def _container() -> dict:
    return load("deployment.yaml")["spec"]["template"]["spec"]["containers"][0]


def test_probes_use_the_servers_health_names() -> None:
    c = _container()
    assert c["readinessProbe"]["grpc"]["service"] in server.READINESS_NAMES
    assert c["livenessProbe"]["grpc"]["service"] == server.LIVENESS_NAME
    assert c["startupProbe"]["grpc"]["service"] == server.LIVENESS_NAME
    cfg = load("configmap.yaml")["data"]
    ports = {p["name"]: p["containerPort"] for p in c["ports"]}
    assert ports == {
        "grpc": int(cfg["SREFINER_PORT"]),
        "metrics": int(cfg["SREFINER_METRICS_PORT"]),
        "health": int(cfg["SREFINER_HEALTH_PORT"]),
    }
    for probe in ("startupProbe", "readinessProbe", "livenessProbe"):
        assert c[probe]["grpc"]["port"] == ports["health"]  # plaintext health-only port: the gRPC port needs TLS
    ann = load("deployment.yaml")["spec"]["template"]["metadata"]["annotations"]
    assert int(ann["prometheus.io/port"]) == ports["metrics"]


def test_services_target_named_ports() -> None:
    svc, headless, grpc_svc = load("service.yaml"), load("service-metrics.yaml"), load("service-grpc.yaml")
    assert {p["targetPort"] for p in svc["spec"]["ports"]} == {"grpc", "metrics"}
    assert headless["spec"]["clusterIP"] == "None" and headless["spec"]["publishNotReadyAddresses"] is True
    # gRPC clients balance per call over the pod addresses only if the Service is headless and lists ready pods
    assert grpc_svc["spec"]["clusterIP"] == "None" and not grpc_svc["spec"].get("publishNotReadyAddresses")
    assert [p["targetPort"] for p in grpc_svc["spec"]["ports"]] == ["grpc"]
    selector = load("deployment.yaml")["spec"]["selector"]["matchLabels"]
    for doc in (svc, headless, grpc_svc, load("pdb.yaml")):
        sel = doc["spec"]["selector"]
        assert sel.get("matchLabels", sel) == selector


def test_security_context_is_locked_down() -> None:
    pod = load("deployment.yaml")["spec"]["template"]["spec"]
    sc = pod["containers"][0]["securityContext"]
    assert sc["runAsNonRoot"] and sc["runAsUser"] == 10001
    assert sc["readOnlyRootFilesystem"] is True and sc["allowPrivilegeEscalation"] is False
    assert sc["capabilities"]["drop"] == ["ALL"] and "add" not in sc["capabilities"]
    seccomp = sc["seccompProfile"]["type"], pod["securityContext"]["seccompProfile"]["type"]
    assert seccomp == ("RuntimeDefault", "RuntimeDefault")
    assert pod["automountServiceAccountToken"] is False
    res = pod["containers"][0]["resources"]
    assert res["requests"]["cpu"] and res["limits"]["memory"]


def test_termination_grace_covers_prestop_and_drain() -> None:
    pod = load("deployment.yaml")["spec"]["template"]["spec"]
    cfg = load("configmap.yaml")["data"]
    pre_stop = pod["containers"][0]["lifecycle"]["preStop"]["sleep"]["seconds"]
    drain = float(cfg["SREFINER_DRAIN_DELAY_S"]) + float(cfg["SREFINER_GRACE_S"])
    assert pod["terminationGracePeriodSeconds"] >= pre_stop + drain + 5


def test_configmap_keys_are_server_settings() -> None:
    data = load("configmap.yaml")["data"]
    known = {ENV_PREFIX + f.name.upper() for f in fields(ServiceConfig)} | {"OMP_NUM_THREADS"}
    assert set(data) <= known, set(data) - known
    assert data["SREFINER_MODEL_DIR"] == "/opt/srefiner/models"  # where deploy/Dockerfile puts the models
    assert (REPO / "deploy" / "Dockerfile").read_text().count("/opt/srefiner/models") >= 2


def test_tls_and_tokens_come_from_mounted_secrets() -> None:
    cfg = load("configmap.yaml")["data"]
    pod = load("deployment.yaml")["spec"]["template"]["spec"]
    mounts = {m["name"]: m for m in pod["containers"][0]["volumeMounts"]}
    secrets = {v["name"]: v["secret"]["secretName"] for v in pod["volumes"] if "secret" in v}
    assert secrets == {"tls": "srefiner-tls", "tokens": "srefiner-tokens"}
    for key, volume in (("SREFINER_TLS_CERT", "tls"), ("SREFINER_TLS_KEY", "tls"), ("SREFINER_TOKEN_FILE", "tokens")):
        assert cfg[key].startswith(mounts[volume]["mountPath"] + "/") and mounts[volume]["readOnly"] is True
    assert cfg["SREFINER_HOST"] == "0.0.0.0" and cfg["SREFINER_TLS_CERT"]  # all interfaces only with TLS on


def test_network_policy_admits_only_labelled_clients_and_prometheus() -> None:
    pol = load("networkpolicy.yaml")
    assert pol["spec"]["podSelector"]["matchLabels"] == load("deployment.yaml")["spec"]["selector"]["matchLabels"]
    assert pol["spec"]["policyTypes"] == ["Ingress"]
    rules = {r["ports"][0]["port"]: r.get("from") for r in pol["spec"]["ingress"]}
    assert set(rules) == {"grpc", "metrics", "health"}
    assert rules["grpc"][0]["podSelector"]["matchLabels"] == {"srefiner.io/client": "true"}
    assert rules["metrics"][0]["podSelector"]["matchLabels"] == {"app.kubernetes.io/name": "prometheus"}
    assert rules["health"] is None  # health answers grpc.health.v1 only
    assert "networkpolicy.yaml" in load("kustomization.yaml")["resources"]
