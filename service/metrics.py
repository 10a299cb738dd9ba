"""Prometheus metrics, declared once at module level (names are a contract: see service/METRICS.md)."""

from __future__ import annotations

from wsgiref.simple_server import WSGIServer

from prometheus_client import Counter, Gauge, Histogram, start_http_server

# seconds: 0.5 ms .. 2.5 s, dense around the 1-20 ms budget
LATENCY_BUCKETS = (
    0.0005,
    0.001,
    0.002,
    0.003,
    0.005,
    0.0075,
    0.01,
    0.015,
    0.02,
    0.03,
    0.05,
    0.075,
    0.1,
    0.15,
    0.25,
    0.5,
    1.0,
    2.5,
)
AGENT_BUCKETS = ((8, "1-8"), (16, "9-16"), (32, "17-32"), (64, "33-64"), (128, "65-128"))
REJECT_REASONS = (
    "queue_full",
    "busy",
    "deadline",
    "cancelled",
    "invalid",
    "too_large",
    "unauthenticated",
    "permission_denied",
)

SCENE_LATENCY = Histogram(
    "srefiner_scene_latency_seconds",
    "Server time per scene: its request's latency, shared among the request's scenes pro rata by agents",
    ["method", "agents"],
    buckets=LATENCY_BUCKETS,
)
REQUEST_LATENCY = Histogram(
    "srefiner_request_latency_seconds",
    "Server time per RPC, arrival to response",
    ["method"],
    buckets=LATENCY_BUCKETS,
)
QUEUE_TIME = Histogram(
    "srefiner_queue_time_seconds",
    "Time a request's scenes waited in the batching queue",
    ["model"],
    buckets=LATENCY_BUCKETS,
)
INFERENCE = Histogram(
    "srefiner_inference_seconds",
    "onnxruntime run() time per executed batch",
    ["model"],
    buckets=LATENCY_BUCKETS,
)
BATCH_SCENES = Histogram(
    "srefiner_batch_scenes", "Scenes per executed batch", ["model"], buckets=(1, 2, 4, 8, 16, 32, 64, 128)
)
BATCH_AGENTS = Histogram(
    "srefiner_batch_agents",
    "Real (unpadded) agents per executed batch",
    ["model"],
    buckets=(8, 16, 32, 64, 128, 256, 512, 1024, 2048, 4096),
)
QUEUE_DEPTH = Gauge("srefiner_queue_depth", "Scenes waiting in the batching queues")
INFLIGHT = Gauge("srefiner_inflight_requests", "RPCs being handled")
REQUESTS = Counter("srefiner_requests_total", "RPCs by method and final gRPC code", ["method", "code"])
REJECTIONS = Counter(
    "srefiner_rejections_total",
    "Refused work: queue_full/busy/overload/deadline/cancelled/too_large/unauthenticated/permission_denied per "
    "request, invalid per scene",
    ["reason"],
)
NONFINITE = Counter(
    "srefiner_nonfinite_outputs_total", "Scenes whose model output had NaN/Inf (answered INTERNAL)", ["model"]
)
LANE_CACHE = Counter(
    "srefiner_lane_cache_lookups_total", "Scenes whose lanes were looked up in the lane cache, by result", ["result"]
)
READY = Gauge("srefiner_ready", "1 when models are loaded and warmed and the server is not draining")
MODEL_INFO = Gauge(
    "srefiner_model_info",
    "Loaded model provenance (value 1)",
    ["model", "version", "sha256", "onnxruntime", "intra_op_threads", "inter_op_threads"],
)

for _reason in REJECT_REASONS:
    REJECTIONS.labels(_reason)
for _result in ("hit", "miss"):
    LANE_CACHE.labels(_result)


def agent_bucket(n: int) -> str:
    """Label of the agents bucket holding n (n <= MAX_AGENTS = 128)."""
    for top, label in AGENT_BUCKETS:
        if n <= top:
            return label
    return AGENT_BUCKETS[-1][1]


def serve_metrics(host: str, port: int) -> tuple[WSGIServer, int]:
    """Start the /metrics HTTP endpoint on a daemon thread; returns (server, bound port). Stop it with
    `stop_metrics`."""
    server, _thread = start_http_server(port, addr=host)
    return server, int(server.server_port)


def stop_metrics(server: WSGIServer) -> None:
    """Stop serving /metrics and close its listening socket."""
    server.shutdown()
    server.server_close()
