"""Prometheus config, recording/alert rules (promtool check + unit tests) and the Grafana dashboard:
every srefiner_* name and label they use must be one the server declares (service/metrics.py,
and service/METRICS.md when it exists)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import yaml
from prometheus_client.metrics import MetricWrapperBase

from service import metrics as server_metrics
from tests.deploy.conftest import DEPLOY, REPO, run

PROM = DEPLOY / "prometheus"
RULE_FILES = sorted((PROM / "rules").glob("*.yml"))
DASHBOARD = DEPLOY / "grafana" / "srefiner.json"
SUFFIXES = {"counter": ("_total", "_created"), "histogram": ("_bucket", "_sum", "_count", "_created"), "gauge": ("",)}
GENERIC_LABELS = {"le", "instance", "job", "namespace", "pod"}
NAME = re.compile(r"\bsrefiner_[a-z0-9_]+")


def declared() -> dict[str, set[str]]:
    """Every sample name the server can export -> its label names."""
    out: dict[str, set[str]] = {}
    for obj in vars(server_metrics).values():
        if isinstance(obj, MetricWrapperBase):
            for fam in obj.describe():
                for suffix in SUFFIXES[fam.type]:
                    out[fam.name + suffix] = set(obj._labelnames) | ({"le"} if suffix == "_bucket" else set())
    return out


def exprs() -> list[tuple[str, str]]:
    """(where, PromQL) for every rule and dashboard query."""
    found = []
    for path in RULE_FILES:
        for group in yaml.safe_load(path.read_text())["groups"]:
            found += [(f"{path.name}:{r.get('record') or r['alert']}", r["expr"]) for r in group["rules"]]
    dash = json.loads(DASHBOARD.read_text())
    for panel in dash["panels"]:
        found += [(f"dashboard:{panel['title']}", t["expr"]) for t in panel["targets"]]
    for var in dash["templating"]["list"]:
        if var["type"] == "query":
            found.append((f"dashboard:${var['name']}", var["definition"]))
    return found


def test_promtool_check_config(tool) -> None:  # noqa: ANN001
    proc = run([tool("promtool"), "check", "config", str(PROM / "prometheus.yml")])
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.count("SUCCESS") >= 3  # the config and both rule files


def test_promtool_check_rules(tool) -> None:  # noqa: ANN001
    proc = run([tool("promtool"), "check", "rules", *map(str, RULE_FILES)])
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_promtool_rule_unit_tests(tool) -> None:  # noqa: ANN001
    proc = run([tool("promtool"), "test", "rules", str(PROM / "tests" / "rules_test.yml")])
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_rule_unit_tests_catch_a_changed_budget(tool, tmp_path: Path) -> None:  # noqa: ANN001
    """The unit tests pin the alert thresholds: a 0.2 s budget must make them fail."""
    (tmp_path / "rules").mkdir()
    (tmp_path / "tests").mkdir()
    for path in RULE_FILES:
        (tmp_path / "rules" / path.name).write_text(path.read_text().replace("> 0.05", "> 0.2"))
    (tmp_path / "tests" / "rules_test.yml").write_text((PROM / "tests" / "rules_test.yml").read_text())
    proc = run([tool("promtool"), "test", "rules", str(tmp_path / "tests" / "rules_test.yml")])
    assert proc.returncode != 0 and "SrefinerSceneLatencyP99OverBudget" in proc.stdout + proc.stderr


def test_every_expression_uses_declared_names_and_labels() -> None:
    names = declared()
    recorded = {
        r["record"]
        for p in RULE_FILES
        for g in yaml.safe_load(p.read_text())["groups"]
        for r in g["rules"]
        if "record" in r
    }
    assert len(exprs()) > 15
    for where, expr in exprs():
        used = set(NAME.findall(expr))
        assert used or any(r in expr for r in recorded), where
        assert used <= set(names), (where, used - set(names))
        for metric, matchers in re.findall(r"(srefiner_[a-z0-9_]+)\{([^}]*)\}", expr):
            keys = set(re.findall(r"(\w+)\s*(?:=~|!~|!=|=)", matchers))
            assert keys <= names[metric] | GENERIC_LABELS, (where, metric, keys)
        allowed = set().union(*(names[n] for n in used)) | GENERIC_LABELS if used else None
        for group in re.findall(r"\bby \(([^)]*)\)", expr):
            labels = {x.strip() for x in group.split(",")}
            if allowed is not None:
                assert labels <= allowed, (where, labels - allowed)


def test_declared_names_include_the_brief(tmp_path: Path) -> None:
    names = declared()
    for n in (
        "srefiner_scene_latency_seconds_bucket",
        "srefiner_queue_depth",
        "srefiner_ready",
        "srefiner_rejections_total",
        "srefiner_requests_total",
        "srefiner_model_info",
    ):
        assert n in names, n
    assert names["srefiner_scene_latency_seconds_bucket"] == {"method", "agents", "le"}


def test_metrics_md_matches_the_module() -> None:
    md = REPO / "service" / "METRICS.md"
    assert md.is_file(), "service/METRICS.md documents every metric and must exist"
    documented = set(re.findall(r"`(srefiner_[a-z0-9_]+)", md.read_text()))
    samples = declared()
    families = {
        fam.name
        for obj in vars(server_metrics).values()
        if isinstance(obj, MetricWrapperBase)
        for fam in obj.describe()
    }
    unknown = {d for d in documented if d not in samples and d not in families}
    assert not unknown, f"METRICS.md names not exported by service/metrics.py: {unknown}"
    undocumented = {f for f in families if f not in documented and f + "_total" not in documented}
    assert not undocumented, f"exported but not in METRICS.md: {undocumented}"
