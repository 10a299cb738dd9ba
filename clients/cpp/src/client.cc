// SRefiner C++ client: conversions between the planning-stack structs and the proto, and the gRPC calls.
#include "srefiner/client.h"

#include <grpcpp/grpcpp.h>

#include <exception>
#include <utility>

#include "grpc/health/v1/health.grpc.pb.h"
#include "srefiner/v1/refiner.grpc.pb.h"

namespace srefiner {

// Kept identical to service/client.py SERVICE_CONFIG (tests/clients/test_cpp_interop.py checks it).
const char* const kServiceConfig =
    R"({"loadBalancingConfig": [{"round_robin": {}}], "healthCheckConfig": {"serviceName": ""}, )"
    R"("methodConfig": [{"name": [{"service": "srefiner.v1.RefinerService"}], "retryPolicy": )"
    R"({"maxAttempts": 4, "initialBackoff": "0.05s", "maxBackoff": "0.5s", "backoffMultiplier": 2, )"
    R"("retryableStatusCodes": ["UNAVAILABLE"]}}]})";

namespace {

constexpr int kInternal = 13;

const char* const kCodeNames[] = {"OK",
                                  "CANCELLED",
                                  "UNKNOWN",
                                  "INVALID_ARGUMENT",
                                  "DEADLINE_EXCEEDED",
                                  "NOT_FOUND",
                                  "ALREADY_EXISTS",
                                  "PERMISSION_DENIED",
                                  "RESOURCE_EXHAUSTED",
                                  "FAILED_PRECONDITION",
                                  "ABORTED",
                                  "OUT_OF_RANGE",
                                  "UNIMPLEMENTED",
                                  "INTERNAL",
                                  "UNAVAILABLE",
                                  "DATA_LOSS",
                                  "UNAUTHENTICATED"};

CallStatus FromGrpc(const grpc::Status& s) { return {static_cast<int>(s.error_code()), s.error_message()}; }

std::shared_ptr<grpc::ChannelCredentials> Credentials(const Options& o) {
  if (!o.tls) return grpc::InsecureChannelCredentials();
  grpc::SslCredentialsOptions ssl;
  ssl.pem_root_certs = o.root_ca_pem;
  ssl.pem_cert_chain = o.client_cert_pem;
  ssl.pem_private_key = o.client_key_pem;
  return grpc::SslCredentials(ssl);
}

void ToProto(const Agent& a, v1::Agent* out) {
  out->set_id(a.id);
  out->set_x(a.x);
  out->set_y(a.y);
  out->set_heading(a.heading);
  for (const Point& p : a.history) {
    out->add_history_xy(p.x);
    out->add_history_xy(p.y);
  }
  for (bool v : a.history_valid) out->add_history_valid(v);
  out->mutable_modes_xy()->Add(a.modes_xy.begin(), a.modes_xy.end());
  out->mutable_mode_probs()->Add(a.mode_probs.begin(), a.mode_probs.end());
  if (a.length) out->set_length(*a.length);
  if (a.width) out->set_width(*a.width);
}

void ToProto(const Lane& l, v1::Lane* out) {
  for (const Point& p : l.points) {
    out->add_points_xy(p.x);
    out->add_points_xy(p.y);
  }
  if (l.width) out->set_width(*l.width);
  out->set_one_way(l.one_way);
  out->set_intersection(l.intersection);
  out->set_subtype(static_cast<v1::LaneSubtype>(l.subtype));
}

std::vector<Point> Points(const google::protobuf::RepeatedField<float>& xy) {
  std::vector<Point> out(static_cast<size_t>(xy.size() / 2));
  for (size_t i = 0; i < out.size(); ++i) out[i] = {xy[2 * i], xy[2 * i + 1]};
  return out;
}

template <typename T>
std::vector<T> Vec(const google::protobuf::RepeatedField<T>& r) {
  return std::vector<T>(r.begin(), r.end());
}

SceneResult FromProto(const v1::SceneResult& r) {
  SceneResult out;
  out.scene_id = r.scene_id();
  out.code = r.status().code();
  out.message = r.status().message();
  for (const auto& v : r.status().violations()) out.violations.push_back({v.field(), v.description()});
  for (const auto& a : r.agents()) out.agents.push_back({a.id(), Vec(a.refined_xy()), Vec(a.baseline_xy())});
  out.mode_probs = Vec(r.mode_probs());
  return out;
}

}  // namespace

std::string CallStatus::code_name() const {
  if (code >= 0 && code < static_cast<int>(sizeof(kCodeNames) / sizeof(kCodeNames[0]))) return kCodeNames[code];
  return "CODE_" + std::to_string(code);
}

void ToProto(const Scene& scene, v1::Scene* out) {
  out->set_scene_id(scene.id);
  for (const Agent& a : scene.agents) ToProto(a, out->add_agents());
  for (const Lane& l : scene.lanes) ToProto(l, out->add_lanes());
  out->mutable_mode_probs()->Add(scene.mode_probs.begin(), scene.mode_probs.end());
}

Scene FromProto(const v1::Scene& s) {
  Scene out;
  out.id = s.scene_id();
  for (const auto& a : s.agents()) {
    Agent agent;
    agent.id = a.id();
    agent.x = a.x();
    agent.y = a.y();
    agent.heading = a.heading();
    agent.history = Points(a.history_xy());
    agent.history_valid.assign(a.history_valid().begin(), a.history_valid().end());
    agent.modes_xy = Vec(a.modes_xy());
    agent.mode_probs = Vec(a.mode_probs());
    if (a.has_length()) agent.length = a.length();
    if (a.has_width()) agent.width = a.width();
    out.agents.push_back(std::move(agent));
  }
  for (const auto& l : s.lanes()) {
    Lane lane;
    lane.points = Points(l.points_xy());
    if (l.has_width()) lane.width = l.width();
    lane.one_way = l.one_way();
    lane.intersection = l.intersection();
    lane.subtype = static_cast<LaneSubtype>(l.subtype());
    out.lanes.push_back(std::move(lane));
  }
  out.mode_probs = Vec(s.mode_probs());
  return out;
}

std::vector<SceneResult> FromProto(const v1::RefineResponse& response) {
  std::vector<SceneResult> out;
  out.reserve(static_cast<size_t>(response.results_size()));
  for (const auto& r : response.results()) out.push_back(FromProto(r));
  return out;
}

struct Client::Impl {
  Options options;
  std::shared_ptr<grpc::Channel> channel;
  std::unique_ptr<v1::RefinerService::Stub> stub;
  std::unique_ptr<grpc::health::v1::Health::Stub> health;

  void Prepare(grpc::ClientContext* ctx, std::chrono::milliseconds deadline) const {
    auto d = deadline.count() > 0 ? deadline : options.deadline;
    ctx->set_deadline(std::chrono::system_clock::now() + d);
    if (!options.bearer_token.empty()) ctx->AddMetadata("authorization", "Bearer " + options.bearer_token);
  }
};

Client::Client(const Options& options) : impl_(std::make_unique<Impl>()) {
  impl_->options = options;
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(options.max_message_bytes);
  args.SetMaxSendMessageSize(options.max_message_bytes);
  if (options.balanced) args.SetServiceConfigJSON(kServiceConfig);
  impl_->channel = grpc::CreateCustomChannel(options.target, Credentials(options), args);
  impl_->stub = v1::RefinerService::NewStub(impl_->channel);
  impl_->health = grpc::health::v1::Health::NewStub(impl_->channel);
}

Client::~Client() = default;

CallStatus Client::RefineProto(const v1::RefineRequest& request, v1::RefineResponse* response,
                               std::chrono::milliseconds deadline) {
  try {
    grpc::ClientContext ctx;
    impl_->Prepare(&ctx, deadline);
    return FromGrpc(impl_->stub->Refine(&ctx, request, response));
  } catch (const std::exception& e) {
    return {kInternal, std::string("client: ") + e.what()};
  }
}

CallStatus Client::Refine(const std::vector<Scene>& scenes, std::vector<SceneResult>* results,
                          std::chrono::milliseconds deadline) {
  try {
    v1::RefineRequest request;
    for (const Scene& s : scenes) ToProto(s, request.add_scenes());
    v1::RefineResponse response;
    CallStatus status = RefineProto(request, &response, deadline);
    if (status.ok()) *results = FromProto(response);
    return status;
  } catch (const std::exception& e) {
    return {kInternal, std::string("client: ") + e.what()};
  }
}

CallStatus Client::GetModelInfo(ModelInfo* info) {
  try {
    grpc::ClientContext ctx;
    impl_->Prepare(&ctx, std::chrono::milliseconds{0});
    v1::GetModelInfoResponse r;
    grpc::Status s = impl_->stub->GetModelInfo(&ctx, v1::GetModelInfoRequest(), &r);
    if (s.ok()) {
      *info = {r.history_steps(), r.future_steps(), r.num_modes(), r.dt_s(), r.refiner().version(),
               r.refiner().sha256(), r.baseline().version(), r.baseline().sha256()};
    }
    return FromGrpc(s);
  } catch (const std::exception& e) {
    return {kInternal, std::string("client: ") + e.what()};
  }
}

CallStatus Client::Health(const std::string& service, bool* serving) {
  try {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + impl_->options.deadline);
    grpc::health::v1::HealthCheckRequest request;
    request.set_service(service);
    grpc::health::v1::HealthCheckResponse response;
    grpc::Status s = impl_->health->Check(&ctx, request, &response);
    *serving = s.ok() && response.status() == grpc::health::v1::HealthCheckResponse::SERVING;
    return FromGrpc(s);
  } catch (const std::exception& e) {
    return {kInternal, std::string("client: ") + e.what()};
  }
}

}  // namespace srefiner
