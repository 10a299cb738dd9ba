// SRefiner C++ client: refine a forecaster's K joint modes through the SRefiner gRPC service.
//
// Frames and units are those of the proto (protos/srefiner/v1/refiner.proto): every coordinate of one scene
// is in one metric frame chosen by the caller (metres, radians); the service answers in the same frame.
// Sizes come from the service (GetModelInfo): K modes x T future steps, H history steps.
//
// No exception crosses this API: every call returns a CallStatus (the gRPC status code and message) and
// per-scene results carry their own status (a malformed scene is rejected alone, with field paths).
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace srefiner {

namespace v1 {
class RefineRequest;
class RefineResponse;
class Scene;
}  // namespace v1

struct Point {
  float x = 0.0f;
  float y = 0.0f;
};

// One agent at the present step, with its observed history and the forecaster's modes.
struct Agent {
  int64_t id = 0;
  float x = 0.0f, y = 0.0f, heading = 0.0f;  // present pose (m, m, rad)
  std::vector<Point> history;                // H points, oldest first, the present last (empty: none)
  std::vector<bool> history_valid;           // H flags (empty: every history point valid)
  std::vector<float> modes_xy;               // K x T x 2 floats, mode-major: modes_xy[(k*T + t)*2 + {0,1}]
  std::vector<float> mode_probs;             // K per-agent probabilities (empty: none)
  std::optional<float> length, width;        // m (absent: the service's default size)
};

enum class LaneSubtype { kUnspecified = 0, kRoad = 1, kHighway = 2, kOther = 3 };

// One lane centreline polyline (any length; the service cuts and resamples it).
struct Lane {
  std::vector<Point> points;
  std::optional<float> width;  // m
  bool one_way = false;
  bool intersection = false;
  LaneSubtype subtype = LaneSubtype::kUnspecified;
};

struct Scene {
  std::string id;
  std::vector<Agent> agents;
  std::vector<Lane> lanes;
  std::vector<float> mode_probs;  // K joint-mode probabilities of the scene (empty: none)
};

struct Violation {
  std::string field;  // proto field path, e.g. "scenes[0].agents[3].x"
  std::string description;
};

struct AgentResult {
  int64_t id = 0;
  std::vector<float> refined_xy;   // K x T x 2, same layout as Agent::modes_xy
  std::vector<float> baseline_xy;  // the modes that were refined (Predict only)
};

struct SceneResult {
  std::string scene_id;
  int code = 0;  // google.rpc code of this scene: 0 OK, 3 INVALID_ARGUMENT, 13 INTERNAL, ...
  std::string message;
  std::vector<Violation> violations;
  std::vector<AgentResult> agents;
  std::vector<float> mode_probs;
  bool ok() const { return code == 0; }
};

// The outcome of one call: a gRPC status code (0 OK, 4 DEADLINE_EXCEEDED, 8 RESOURCE_EXHAUSTED,
// 14 UNAVAILABLE, 16 UNAUTHENTICATED, ...) and the server's (or the client's) message.
struct CallStatus {
  int code = 0;
  std::string message;
  bool ok() const { return code == 0; }
  std::string code_name() const;
};

struct ModelInfo {
  int history_steps = 0, future_steps = 0, num_modes = 0;
  float dt_s = 0.0f;
  std::string refiner_version, refiner_sha256, baseline_version, baseline_sha256;
};

struct Options {
  // gRPC target: "host:port", "dns:///srefiner-grpc.srefiner.svc.cluster.local:50051" (the headless
  // Service: one address per pod), or "ipv4:10.0.0.1:50051,10.0.0.2:50051".
  std::string target = "127.0.0.1:50051";
  std::chrono::milliseconds deadline{1000};  // per call unless a call gives its own
  std::string bearer_token;                  // sent as "authorization: Bearer <token>" when not empty
  bool tls = false;                          // TLS with the PEMs below (empty root CA: system roots)
  std::string root_ca_pem, client_cert_pem, client_key_pem;  // client cert + key: mTLS
  // round_robin over every resolved address, client-side health checking, retry on UNAVAILABLE
  // (the Python client's SERVICE_CONFIG); false: one connection to the first address.
  bool balanced = true;
  int max_message_bytes = 32 * 1024 * 1024;
};

class Client {
 public:
  explicit Client(const Options& options);
  ~Client();
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;

  // Refines the scenes' modes. On an OK CallStatus, `results` holds one SceneResult per scene, in order.
  // A zero `deadline` uses Options::deadline.
  CallStatus Refine(const std::vector<Scene>& scenes, std::vector<SceneResult>* results,
                    std::chrono::milliseconds deadline = std::chrono::milliseconds{0});
  // The same with protobuf messages (e.g. read from a file).
  CallStatus RefineProto(const v1::RefineRequest& request, v1::RefineResponse* response,
                         std::chrono::milliseconds deadline = std::chrono::milliseconds{0});
  CallStatus GetModelInfo(ModelInfo* info);
  // grpc.health.v1 Check of `service` ("" = the whole server; "srefiner.v1.RefinerService" = readiness).
  CallStatus Health(const std::string& service, bool* serving);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Conversions between these structs and the proto messages (exposed for callers that keep protos).
void ToProto(const Scene& scene, v1::Scene* out);
Scene FromProto(const v1::Scene& scene);
std::vector<SceneResult> FromProto(const v1::RefineResponse& response);

// The client's service config (JSON), identical to service/client.py's SERVICE_CONFIG.
extern const char* const kServiceConfig;

}  // namespace srefiner
