// srefiner_refine: send scenes read from a file to the SRefiner service and print the refined modes.
//
//   srefiner_refine --target 127.0.0.1:50051 --in scenes.pb [--out response.pb] [--deadline-ms 1000]
//                   [--token-file F] [--tls-ca F [--tls-cert F --tls-key F]] [--plain-channel] [--quiet]
//   srefiner_refine --target ... --health [--service NAME]   # prints SERVING / NOT_SERVING
//   srefiner_refine --print-service-config                   # the channel's service config (JSON)
//   srefiner_refine --target ... --in scenes.pb --bench 500 --concurrency 8 --scenes-per-request 1
//
// --in holds one serialized srefiner.v1.RefineRequest (protobuf binary; `srefiner refine --save-request`
// or service.client writes one). Its scenes go through the library's planning-stack structs
// (srefiner::FromProto -> srefiner::Client::Refine), as a planning stack would send them. --out writes
// the RefineResponse (protobuf binary). --bench sends 1-scene (or N-scene) requests from `concurrency`
// threads and prints latency percentiles as JSON. Exit status: 0 when the call is OK, 1 on a call error
// (its gRPC code name is printed), 2 on bad usage or unreadable files.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "srefiner/client.h"
#include "srefiner/v1/refiner.pb.h"

namespace {

using Clock = std::chrono::steady_clock;

bool ReadFile(const std::string& path, std::string* out) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return false;
  std::ostringstream ss;
  ss << f.rdbuf();
  *out = ss.str();
  return true;
}

std::string Trim(std::string s) {
  const char* ws = " \t\r\n";
  s.erase(s.find_last_not_of(ws) + 1);
  s.erase(0, s.find_first_not_of(ws));
  return s;
}

struct Args {
  std::map<std::string, std::string> values;
  bool Has(const std::string& k) const { return values.count(k) > 0; }
  std::string Get(const std::string& k, const std::string& def = "") const {
    auto it = values.find(k);
    return it == values.end() ? def : it->second;
  }
};

bool Parse(int argc, char** argv, Args* args) {
  const std::vector<std::string> flags = {"--health", "--plain-channel", "--quiet", "--print-service-config"};
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a.rfind("--", 0) != 0) return false;
    if (std::find(flags.begin(), flags.end(), a) != flags.end()) {
      args->values[a] = "1";
    } else if (i + 1 < argc) {
      args->values[a] = argv[++i];
    } else {
      return false;
    }
  }
  return true;
}

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  double pos = q / 100.0 * static_cast<double>(v.size() - 1);
  size_t lo = static_cast<size_t>(pos);
  size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (v[hi] - v[lo]) * (pos - static_cast<double>(lo));
}

void PrintResults(const std::vector<srefiner::SceneResult>& results, double ms) {
  for (const auto& r : results) {
    std::printf("scene %s: %s", r.scene_id.c_str(), r.ok() ? "OK" : "rejected");
    if (!r.ok()) std::printf(" (code %d: %s)", r.code, r.message.c_str());
    std::printf("\n");
    for (const auto& v : r.violations) std::printf("  %s: %s\n", v.field.c_str(), v.description.c_str());
    for (const auto& a : r.agents) {
      size_t n = a.refined_xy.size();  // K x T x 2, mode-major: the last point is the last mode's end
      if (n >= 2) {
        std::printf("  agent %lld: %zu floats, first (%.3f, %.3f), last (%.3f, %.3f)\n",
                    static_cast<long long>(a.id), n, a.refined_xy[0], a.refined_xy[1], a.refined_xy[n - 2],
                    a.refined_xy[n - 1]);
      }
    }
  }
  std::printf("latency_ms %.3f\n", ms);
}

int Bench(srefiner::Client* client, const std::vector<srefiner::Scene>& scenes, int requests, int concurrency,
          int per_request, std::chrono::milliseconds deadline) {
  std::atomic<int> next{0};
  std::mutex mu;
  std::vector<double> latencies;
  std::map<std::string, int> errors;
  auto worker = [&]() {
    std::vector<srefiner::SceneResult> results;
    for (int i = next++; i < requests; i = next++) {
      std::vector<srefiner::Scene> batch;
      for (int j = 0; j < per_request; ++j) batch.push_back(scenes[(i * per_request + j) % scenes.size()]);
      auto t0 = Clock::now();
      srefiner::CallStatus s = client->Refine(batch, &results, deadline);
      double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
      std::lock_guard<std::mutex> lock(mu);
      if (s.ok()) {
        latencies.push_back(ms);
      } else {
        errors[s.code_name()]++;
      }
    }
  };
  auto t0 = Clock::now();
  std::vector<std::thread> threads;
  for (int c = 0; c < concurrency; ++c) threads.emplace_back(worker);
  for (auto& t : threads) t.join();
  double wall = std::chrono::duration<double>(Clock::now() - t0).count();
  std::printf("{\"requests\": %d, \"ok\": %zu, \"concurrency\": %d, \"scenes_per_request\": %d, "
              "\"wall_s\": %.3f, \"p50_ms\": %.3f, \"p90_ms\": %.3f, \"p99_ms\": %.3f, \"errors\": {",
              requests, latencies.size(), concurrency, per_request, wall, Percentile(latencies, 50),
              Percentile(latencies, 90), Percentile(latencies, 99));
  bool first = true;
  for (const auto& [k, v] : errors) {
    std::printf("%s\"%s\": %d", first ? "" : ", ", k.c_str(), v);
    first = false;
  }
  std::printf("}}\n");
  return errors.empty() ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  Args args;
  bool parsed = Parse(argc, argv, &args);
  if (parsed && args.Has("--print-service-config")) return std::printf("%s\n", srefiner::kServiceConfig), 0;
  if (!parsed || (!args.Has("--in") && !args.Has("--health"))) {
    std::fprintf(stderr,
                 "usage: srefiner_refine --target HOST:PORT (--in REQUEST.pb [--out RESPONSE.pb] | --health)\n"
                 "       [--deadline-ms MS] [--token-file F] [--tls-ca F] [--tls-cert F --tls-key F]\n"
                 "       [--plain-channel] [--quiet] [--bench N --concurrency C --scenes-per-request S]\n");
    return 2;
  }
  srefiner::Options options;
  options.target = args.Get("--target", options.target);
  options.deadline = std::chrono::milliseconds(std::stoll(args.Get("--deadline-ms", "1000")));
  options.balanced = !args.Has("--plain-channel");
  std::string text;
  if (args.Has("--token-file")) {
    if (!ReadFile(args.Get("--token-file"), &text)) return std::fprintf(stderr, "cannot read token file\n"), 2;
    options.bearer_token = Trim(text);
  }
  if (args.Has("--tls-ca")) {
    options.tls = true;
    bool ok = ReadFile(args.Get("--tls-ca"), &options.root_ca_pem);
    if (args.Has("--tls-cert")) {
      ok = ok && ReadFile(args.Get("--tls-cert"), &options.client_cert_pem) &&
           ReadFile(args.Get("--tls-key"), &options.client_key_pem);
    }
    if (!ok) return std::fprintf(stderr, "cannot read a TLS file\n"), 2;
  }
  srefiner::Client client(options);

  if (args.Has("--health")) {
    bool serving = false;
    srefiner::CallStatus s = client.Health(args.Get("--service", ""), &serving);
    if (!s.ok()) return std::printf("%s: %s\n", s.code_name().c_str(), s.message.c_str()), 1;
    std::printf("%s\n", serving ? "SERVING" : "NOT_SERVING");
    return serving ? 0 : 1;
  }

  std::string bytes;
  srefiner::v1::RefineRequest request;
  if (!ReadFile(args.Get("--in"), &bytes) || !request.ParseFromString(bytes)) {
    std::fprintf(stderr, "cannot read a RefineRequest from %s\n", args.Get("--in").c_str());
    return 2;
  }
  std::vector<srefiner::Scene> scenes;
  for (const auto& s : request.scenes()) scenes.push_back(srefiner::FromProto(s));

  if (args.Has("--bench")) {
    if (scenes.empty()) return std::fprintf(stderr, "--bench needs scenes\n"), 2;
    return Bench(&client, scenes, std::stoi(args.Get("--bench")), std::stoi(args.Get("--concurrency", "1")),
                 std::stoi(args.Get("--scenes-per-request", "1")), options.deadline);
  }

  // Through the planning-stack structs: request -> Scene structs -> request, as a planner would build it.
  srefiner::v1::RefineRequest rebuilt;
  for (const auto& s : scenes) srefiner::ToProto(s, rebuilt.add_scenes());
  srefiner::v1::RefineResponse response;
  auto t0 = Clock::now();
  srefiner::CallStatus status = client.RefineProto(rebuilt, &response);
  double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  if (!status.ok()) {
    std::printf("%s: %s\n", status.code_name().c_str(), status.message.c_str());
    return 1;
  }
  if (args.Has("--out")) {
    std::ofstream f(args.Get("--out"), std::ios::binary);
    if (!f || !response.SerializeToOstream(&f)) return std::fprintf(stderr, "cannot write --out\n"), 2;
  }
  if (!args.Has("--quiet")) PrintResults(srefiner::FromProto(response), ms);
  return 0;
}
