// The wire forms of a BatchPredict(256) side by side, for choosing the packed form's number
// type: bytes on the wire, the server's parse + check + conversion to model floats per call,
// and the worst error against the exact doubles for scenes whose road frame is ~10^6 m from
// its origin (UTM, state plane). The candidates: the typed messages, float64 metres, and
// float32 offsets from a per-scene float64 origin (the ego's current point, the best origin a
// client can pick); float32 absolute coordinates for reference.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "client/generated_scenes.h"
#include "model/core/scene_layout.h"
#include "proto/codec/scene_codec.h"
#include "util/flags.h"

namespace trajpred {
namespace {

namespace v1 = trajpred::v1;
using Clock = std::chrono::steady_clock;

constexpr int kScenes = 256;
constexpr int kRepeats = 400;

// The median over kRepeats of `run`'s wall time, in microseconds.
template <typename Fn>
double MedianMicros(Fn run) {
  std::vector<double> times;
  for (int r = 0; r < kRepeats; ++r) {
    const Clock::time_point start = Clock::now();
    run();
    times.push_back(std::chrono::duration<double, std::micro>(Clock::now() - start).count());
  }
  std::nth_element(times.begin(), times.begin() + times.size() / 2, times.end());
  return times[times.size() / 2];
}

// A float32-offsets request as it would travel: per scene the float64 origin, then 288 float32.
std::string Float32Offsets(const v1::BatchPredictRequest& typed) {
  std::string bytes;
  for (const v1::Scene& scene : typed.scenes()) {
    const v1::Point& o = scene.tracks(kEgoSlot).points(kHistoryPoints - 1);
    const double origin[2] = {o.x(), o.y()};
    bytes.append(reinterpret_cast<const char*>(origin), sizeof origin);
    for (const v1::Track& track : scene.tracks()) {
      for (const v1::Point& p : track.points()) {
        const float xy[2] = {static_cast<float>(p.x() - origin[0]),
                             static_cast<float>(p.y() - origin[1])};
        bytes.append(reinterpret_cast<const char*>(xy), sizeof xy);
      }
    }
  }
  return bytes;
}

int Run() {
  std::mt19937_64 rng(1);
  v1::BatchPredictRequest typed;
  for (int i = 0; i < kScenes; ++i) {
    // Scenes spread over ~10^6 m of UTM-like easting and northing.
    *typed.add_scenes() = client::GenerateScene(rng, 1e6 + 37.0 * i, 1e6 + 91.0 * i);
  }
  v1::BatchPredictRequest packed;
  packed.mutable_packed_scenes()->set_count(kScenes);
  for (const v1::Scene& s : typed.scenes()) {
    (void)api::AppendPackedScene(s, packed.mutable_packed_scenes()->mutable_xy());
  }
  v1::BatchPredictRequest offsets;
  offsets.mutable_packed_scenes()->set_count(kScenes);
  offsets.mutable_packed_scenes()->set_xy(Float32Offsets(typed));
  const std::string typed_wire = typed.SerializeAsString();
  const std::string packed_wire = packed.SerializeAsString();
  const std::string offsets_wire = offsets.SerializeAsString();

  std::vector<float> model_in(static_cast<size_t>(kScenes) * kSceneFloats);
  std::vector<api::EgoOrigin> origins(kScenes);
  const double typed_us = MedianMicros([&] {
    v1::BatchPredictRequest r;
    r.ParseFromString(typed_wire);
    for (int i = 0; i < kScenes; ++i) {
      (void)api::EncodeScene(r.scenes(i), "scene", model_in.data() + i * kSceneFloats, &origins[i]);
    }
  });
  const double packed_us = MedianMicros([&] {
    v1::BatchPredictRequest r;
    r.ParseFromString(packed_wire);
    const char* xy = r.packed_scenes().xy().data();
    for (int i = 0; i < kScenes; ++i) {
      (void)api::EncodePackedScene(xy + i * api::kPackedSceneBytes, "scene",
                                   model_in.data() + i * kSceneFloats, &origins[i]);
    }
  });
  // float32 offsets: the same checks would have to run on origin + offset in double, so the
  // conversion to model floats is measured with a stand-in of the same work per point.
  std::vector<float> offsets_in(model_in.size());
  const double offsets_us = MedianMicros([&] {
    v1::BatchPredictRequest r;
    r.ParseFromString(offsets_wire);
    const char* p = r.packed_scenes().xy().data();
    for (int i = 0; i < kScenes; ++i) {
      double origin[2];
      std::memcpy(origin, p, sizeof origin);
      p += sizeof origin;
      float xy[kSceneFloats];
      std::memcpy(xy, p, sizeof xy);
      p += sizeof xy;
      const float* ego = xy + SceneIndex(kEgoSlot, kHistoryPoints - 1, 0);
      for (size_t k = 0; k < kSceneFloats; ++k) {
        const double abs = origin[k % 2] + static_cast<double>(xy[k]);
        const double ego_abs = origin[k % 2] + static_cast<double>(ego[k % 2]);
        if (!std::isfinite(abs)) return;
        offsets_in[i * kSceneFloats + k] =
            static_cast<float>((abs - ego_abs) * (1.0 / kMetresPerFoot));
      }
    }
  });

  // Worst errors against the exact doubles, in metres: of the coordinates a form carries, and
  // of the model input (ego-centred feet) it leads to, against the typed form's.
  double offsets_coordinate = 0, absolute32_coordinate = 0, offsets_model = 0, packed_model = 0;
  std::vector<float> typed_in(model_in.size()), packed_in(model_in.size());
  const char* xy = offsets.packed_scenes().xy().data();
  for (int i = 0; i < kScenes; ++i) {
    const v1::Scene& s = typed.scenes(i);
    api::EgoOrigin o;
    (void)api::EncodeScene(s, "scene", typed_in.data() + i * kSceneFloats, &o);
    (void)api::EncodePackedScene(packed.packed_scenes().xy().data() + i * api::kPackedSceneBytes,
                                 "scene", packed_in.data() + i * kSceneFloats, &o);
    double origin[2];
    std::memcpy(origin, xy, sizeof origin);
    xy += sizeof origin;
    float off[kSceneFloats];
    std::memcpy(off, xy, sizeof off);
    xy += sizeof off;
    for (int slot = 0; slot < kSlots; ++slot) {
      for (int t = 0; t < kHistoryPoints; ++t) {
        const v1::Point& p = s.tracks(slot).points(t);
        const double exact[2] = {p.x(), p.y()};
        for (int c = 0; c < 2; ++c) {
          const size_t k = SceneIndex(slot, t, c);
          const double got = origin[c] + static_cast<double>(off[k]);
          offsets_coordinate = std::max(offsets_coordinate, std::fabs(got - exact[c]));
          absolute32_coordinate =
              std::max(absolute32_coordinate,
                       std::fabs(static_cast<double>(static_cast<float>(exact[c])) - exact[c]));
          const double centred = got - origin[c];  // the origin is the ego's point
          const float model = static_cast<float>(centred / kMetresPerFoot);
          offsets_model = std::max(offsets_model,
                                   std::fabs(static_cast<double>(model) -
                                             static_cast<double>(typed_in[i * kSceneFloats + k])) *
                                       kMetresPerFoot);
          packed_model = std::max(packed_model,
                                  std::fabs(static_cast<double>(packed_in[i * kSceneFloats + k]) -
                                            static_cast<double>(typed_in[i * kSceneFloats + k])) *
                                      kMetresPerFoot);
        }
      }
    }
  }
  std::printf("BatchPredict(%d) request, scenes at ~1e6 m; parse + check + convert, median of %d\n",
              kScenes, kRepeats);
  std::printf("%-34s %10s %12s %14s %16s\n", "form", "bytes", "µs per call", "coord error m",
              "model-input err m");
  std::printf("%-34s %10zu %12.1f %14s %16s\n", "typed (Point messages)", typed_wire.size(),
              typed_us, "0", "0");
  std::printf("%-34s %10zu %12.1f %14s %16.3g\n", "packed float64 metres", packed_wire.size(),
              packed_us, "0", packed_model);
  std::printf("%-34s %10zu %12.1f %14.3g %16.3g\n", "float32 offsets + float64 origin",
              offsets_wire.size(), offsets_us, offsets_coordinate, offsets_model);
  std::printf("%-34s %10zu %12s %14.3g %16s\n", "float32 absolute (reference)",
              offsets_wire.size() - kScenes * 16, "-", absolute32_coordinate, "-");
  return 0;
}

}  // namespace
}  // namespace trajpred

int main(int argc, char** argv) {
  const std::vector<std::string> positionals = trajpred::ParseFlagsOrExit(
      argc, argv, "wire_bench",
      "usage: wire_bench\nThe wire forms of a BatchPredict(256): bytes, parse + conversion time "
      "per call, worst error at 10^6 m (docs/BENCHMARKS.md).");
  if (!positionals.empty()) {
    return trajpred::UsageError("wire_bench", "takes no arguments, got '" + positionals[0] + "'");
  }
  return trajpred::Run();
}
