#include "server/prediction_service.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <limits>
#include <mutex>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "model/core/scene_layout.h"
#include "model/weights/model_file.h"
#include "proto/codec/scene_codec.h"
#include "server/rpc_common.h"

namespace trajpred::server {
namespace {

namespace v1 = trajpred::v1;
using api::DecodeFuture;
using api::EgoOrigin;
using api::EncodePackedScene;
using api::EncodeScene;
using api::SceneProblem;

// Checks a request's packed scenes: not beside the typed field, and whole.
absl::Status PackedInput(bool has_typed, absl::string_view typed_field,
                         const v1::PackedScenes& packed, absl::string_view packed_field,
                         std::optional<int> expected_count) {
  if (has_typed) {
    return absl::InvalidArgumentError(
        absl::StrCat("set ", typed_field, " or ", packed_field, ", not both"));
  }
  return api::CheckPackedScenes(packed, packed_field, expected_count);
}

// Why `model` does not answer a scene with `mask`'s empty slots (FAILED_PRECONDITION naming the
// first of them), or nothing when it does.
std::optional<SceneProblem> UnansweredEmptySlots(const ServedModel& model, SlotMask mask,
                                                 absl::string_view label) {
  if (mask == kAllSlots || SlotUseOf(model.model) != SlotUse::kCompleteScenes) return std::nullopt;
  int slot = 0;
  while (SlotPresent(mask, slot)) ++slot;
  return SceneProblem{
      slot + 1, -1,
      absl::StrCat(label, " slot ", slot + 1, " (", SlotName(slot), ") is empty, and model '",
                   model.name, "' (", ArchitectureName(model.model.architecture),
                   ") was trained on complete scenes only (its metadata has no ", kEmptySlotsKey,
                   "=", kEmptySlotsTrained,
                   "); send all nine tracks, or ask a model that reads the ego alone or was "
                   "trained with empty slots")};
}

absl::Time DeadlineOf(const grpc::CallbackServerContext& ctx) {
  const auto deadline = ctx.deadline();
  if (deadline == std::chrono::system_clock::time_point::max()) return absl::InfiniteFuture();
  return absl::FromChrono(deadline);
}

// Per-call state, on the call's arena (so freed with it).
struct PredictCall {
  std::shared_ptr<const ServedModel> model;
  EgoOrigin origin;
  bool packed_response = false;
  SlotMask mask = kAllSlots;
  float scene[kSceneFloats];
  float future[kFutureFloats];
};

// Flags the answer of `scene` (range flags `flags` under the model's range) in a typed result.
template <typename Result>
void SetOutsideTrainedRange(const ServedModel& model, const float* scene, RangeFlags flags,
                            Result* result) {
  if (flags == 0) return;
  result->set_outside_trained_range(true);
  api::AddRangeExcesses(*RangeOf(model), scene, flags, result->mutable_range_excess());
}

struct BatchCall {
  std::shared_ptr<const ServedModel> model;
  std::vector<float> scenes;
  std::vector<SlotMask> masks;
  std::vector<float> futures;
  std::vector<EgoOrigin> origins;
  std::vector<int> index;  // request index of each scene given to the model
  bool packed_response = false;
  std::atomic<int> pending{0};
  std::mutex mu;
  absl::Status error;  // guarded by mu
};

}  // namespace

grpc::Status ShuttingDownStatus() {
  return grpc::Status(grpc::StatusCode::UNAVAILABLE,
                      "the server is shutting down; retry the call (on another replica)");
}

PredictionService::PredictionService(ModelRegistry* registry, InferenceQueue* queue,
                                     Metrics* metrics, Options options)
    : registry_(registry),
      queue_(queue),
      metrics_(metrics),
      options_(std::move(options)),
      calls_(metrics, options_.delivery,
             [metrics](Method method, absl::Time start, const grpc::Status& status) {
               metrics->RecordRequest(method, status.error_code(), absl::Now() - start);
             }) {
  metrics_->SetCallsCapacity(options_.max_concurrent_calls);
}

grpc::Status PredictionService::Admit(const UnaryCall& call,
                                      const grpc::CallbackServerContext& ctx) {
  if (calls_.draining()) return ShuttingDownStatus();
  if (grpc::Status s = calls_.CheckConnection(call); !s.ok()) return s;
  // The count includes this call.
  if (calls_.in_flight() > options_.max_concurrent_calls) {
    return grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                        absl::StrCat("the server has ", options_.max_concurrent_calls,
                                     " calls in flight, its limit (--max_concurrent_calls); retry "
                                     "with backoff"));
  }
  return CheckBearerToken(ctx, options_.token);
}

bool PredictionService::Finish(UnaryCall& call, const grpc::Status& status,
                               const google::protobuf::MessageLite* response) {
  if (!call.Claim()) return false;
  call.Finish(status, response);
  return true;
}

int PredictionService::Drain(absl::Time deadline) {
  calls_.StartDrain();
  if (calls_.AwaitUnclaimed(deadline)) return 0;
  return calls_.FinishUnclaimed(ShuttingDownStatus());
}

grpc::ServerUnaryReactor* PredictionService::Predict(grpc::CallbackServerContext* ctx,
                                                     const grpc::ByteBuffer* raw,
                                                     grpc::ByteBuffer* raw_response) {
  std::shared_ptr<UnaryCall> call = calls_.Begin(Method::kPredict, ctx, raw_response);
  if (grpc::Status admit = Admit(*call, *ctx); !admit.ok()) {
    Finish(*call, admit);
    return call.get();
  }
  grpc::Status parsed;
  const auto* request = call->Parse<v1::PredictRequest>(*raw, &parsed);
  if (request == nullptr) {
    Finish(*call, parsed);
    return call.get();
  }
  absl::StatusOr<std::shared_ptr<const ServedModel>> model = registry_->Get(request->model());
  if (!model.ok()) {
    Finish(*call, ToGrpcStatus(model.status(), request->model()));
    return call.get();
  }
  auto* state = google::protobuf::Arena::Create<PredictCall>(call->arena());
  state->model = *std::move(model);
  state->packed_response = request->packed_response();
  std::optional<SceneProblem> problem;
  if (request->has_packed_scene()) {
    if (absl::Status s =
            PackedInput(request->has_scene(), "scene", request->packed_scene(), "packed_scene", 1);
        !s.ok()) {
      Finish(*call, ToGrpcStatus(s));
      return call.get();
    }
    const uint32_t mask = api::PackedSlotMask(request->packed_scene(), 0);
    problem = EncodePackedScene(request->packed_scene().xy().data(), "scene", state->scene,
                                &state->origin, mask);
    state->mask = static_cast<SlotMask>(mask);
  } else {
    problem = EncodeScene(request->scene(), "scene", state->scene, &state->origin, &state->mask);
  }
  if (problem) {
    Finish(*call, grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, problem->message));
    return call.get();
  }
  if (std::optional<SceneProblem> p = UnansweredEmptySlots(*state->model, state->mask, "scene")) {
    Finish(*call, grpc::Status(grpc::StatusCode::FAILED_PRECONDITION, p->message));
    return call.get();
  }
  InferenceJob job;
  job.model = state->model;
  job.scenes = state->scene;
  job.masks = &state->mask;
  job.futures = state->future;
  job.n = 1;
  job.may_run_inline = true;
  job.deadline = DeadlineOf(*ctx);
  if (job.deadline <= call->start()) {
    Finish(*call,
           grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED, "the deadline had passed on arrival"));
    return call.get();
  }
  UnaryCall* c = call.get();
  job.cancelled = [c] { return c->cancelled(); };  // the job holds `call` in `done`
  job.done = [this, call, state](const absl::Status& s, const JobTiming& timing) {
    metrics_->RecordQueue(Method::kPredict, timing.queued);
    if (!call->Claim()) return;  // the drain answered it
    if (!s.ok()) {
      call->Finish(ToGrpcStatus(s), nullptr);
      return;
    }
    metrics_->RecordCompute(Method::kPredict, timing.compute);
    auto* response = google::protobuf::Arena::CreateMessage<v1::PredictResponse>(call->arena());
    const RangeFlags flags = api::RangeFlagsOf(RangeOf(*state->model), state->scene);
    SetOutsideTrainedRange(*state->model, state->scene, flags, response);
    metrics_->RecordOutsideTrainedRange(state->model->name, flags != 0);
    if (state->packed_response) {
      v1::PackedTrajectories* packed = response->mutable_packed_trajectory();
      packed->set_count(1);
      packed->mutable_xy()->resize(api::kPackedFutureBytes);
      api::DecodePackedFuture(state->future, state->origin, packed->mutable_xy()->data());
    } else {
      DecodeFuture(state->future, state->origin, response->mutable_trajectory());
    }
    FillModelRef(*state->model, response->mutable_model());
    call->Finish(grpc::Status::OK, response);
  };
  if (absl::Status s = queue_->Submit(std::move(job)); !s.ok()) Finish(*call, ToGrpcStatus(s));
  return call.get();
}

grpc::ServerUnaryReactor* PredictionService::BatchPredict(grpc::CallbackServerContext* ctx,
                                                          const grpc::ByteBuffer* raw,
                                                          grpc::ByteBuffer* raw_response) {
  std::shared_ptr<UnaryCall> call = calls_.Begin(Method::kBatchPredict, ctx, raw_response);
  if (grpc::Status admit = Admit(*call, *ctx); !admit.ok()) {
    Finish(*call, admit);
    return call.get();
  }
  grpc::Status parsed;
  const auto* request = call->Parse<v1::BatchPredictRequest>(*raw, &parsed);
  if (request == nullptr) {
    Finish(*call, parsed);
    return call.get();
  }
  const bool packed_input = request->has_packed_scenes();
  if (packed_input) {
    if (absl::Status s = PackedInput(request->scenes_size() > 0, "scenes", request->packed_scenes(),
                                     "packed_scenes", std::nullopt);
        !s.ok()) {
      Finish(*call, ToGrpcStatus(s));
      return call.get();
    }
  }
  const int n = packed_input ? request->packed_scenes().count() : request->scenes_size();
  if (n > options_.max_batch_scenes) {
    Finish(*call,
           grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                        absl::StrCat("scenes: ", n, " scenes is more than this server's limit of ",
                                     options_.max_batch_scenes, " per call (--max_batch_scenes)")));
    return call.get();
  }
  absl::StatusOr<std::shared_ptr<const ServedModel>> model = registry_->Get(request->model());
  if (!model.ok()) {
    Finish(*call, ToGrpcStatus(model.status(), request->model()));
    return call.get();
  }
  auto* state = google::protobuf::Arena::Create<BatchCall>(call->arena());
  auto* response = google::protobuf::Arena::CreateMessage<v1::BatchPredictResponse>(call->arena());
  state->model = *std::move(model);
  state->packed_response = request->packed_response();
  FillModelRef(*state->model, response->mutable_model());
  state->scenes.resize(static_cast<size_t>(n) * kSceneFloats);
  state->origins.reserve(n);
  state->masks.reserve(n);
  state->index.reserve(n);
  if (state->packed_response) {
    v1::PackedTrajectories* packed = response->mutable_packed_trajectories();
    packed->set_count(n);
    // Every future starts NaN; the refused scenes' stay so.
    packed->mutable_xy()->resize(static_cast<size_t>(n) * api::kPackedFutureBytes);
    const std::vector<float> nan_future(kFutureFloats, std::numeric_limits<float>::quiet_NaN());
    for (int i = 0; i < n; ++i) {
      api::DecodePackedFuture(nan_future.data(), EgoOrigin{},
                              packed->mutable_xy()->data() + i * api::kPackedFutureBytes);
    }
    response->mutable_packed_outside_trained_range()->assign(static_cast<size_t>(n), '\0');
  } else {
    response->mutable_results()->Reserve(n);
  }
  for (int i = 0; i < n; ++i) {
    v1::SceneResult* result = state->packed_response ? nullptr : response->add_results();
    EgoOrigin origin;
    float* out = state->scenes.data() + state->index.size() * kSceneFloats;
    const std::string label = absl::StrCat("scenes[", i, "]");
    SlotMask mask = kAllSlots;
    std::optional<SceneProblem> problem;
    if (packed_input) {
      const uint32_t wire_mask = api::PackedSlotMask(request->packed_scenes(), i);
      problem = EncodePackedScene(request->packed_scenes().xy().data() + i * api::kPackedSceneBytes,
                                  label, out, &origin, wire_mask);
      mask = static_cast<SlotMask>(wire_mask);
    } else {
      problem = EncodeScene(request->scenes(i), label, out, &origin, &mask);
    }
    grpc::StatusCode code = grpc::StatusCode::INVALID_ARGUMENT;
    if (!problem) {
      problem = UnansweredEmptySlots(*state->model, mask, label);
      code = grpc::StatusCode::FAILED_PRECONDITION;
    }
    if (problem) {
      v1::SceneError* error =
          state->packed_response ? response->add_packed_errors() : result->mutable_error();
      error->set_code(static_cast<int>(code));
      error->set_message(problem->message);
      error->set_slot(problem->slot);
      error->set_point(problem->point);
      if (state->packed_response) error->set_scene(i);
      continue;
    }
    state->origins.push_back(origin);
    state->masks.push_back(mask);
    state->index.push_back(i);
  }
  const int valid = static_cast<int>(state->index.size());
  if (valid == 0) {
    Finish(*call, grpc::Status::OK, response);
    return call.get();
  }
  state->scenes.resize(static_cast<size_t>(valid) * kSceneFloats);
  state->futures.resize(static_cast<size_t>(valid) * kFutureFloats);
  const absl::Time deadline = DeadlineOf(*ctx);
  if (deadline <= call->start()) {
    Finish(*call,
           grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED, "the deadline had passed on arrival"));
    return call.get();
  }
  // One chunk per worker, so a large batch uses every core; small batches stay whole.
  const int workers = std::max(1, queue_->options().workers);
  const int chunks =
      std::clamp((valid + options_.min_chunk_scenes - 1) / options_.min_chunk_scenes, 1, workers);
  const int per_chunk = (valid + chunks - 1) / chunks;
  state->pending.store(chunks);
  auto chunk_done = [this, call, state, response](const absl::Status& s) {
    if (!s.ok()) {
      std::lock_guard<std::mutex> lock(state->mu);
      if (state->error.ok()) state->error = s;
    }
    if (state->pending.fetch_sub(1) != 1) return;
    if (!call->Claim()) return;  // the drain answered it
    absl::Status error;
    {
      std::lock_guard<std::mutex> lock(state->mu);
      error = state->error;
    }
    const TrainedRange* range = RangeOf(*state->model);
    int64_t outside = 0;
    if (error.ok() && state->packed_response) {
      char* xy = response->mutable_packed_trajectories()->mutable_xy()->data();
      std::string* flags = response->mutable_packed_outside_trained_range();
      for (size_t k = 0; k < state->index.size(); ++k) {
        api::DecodePackedFuture(state->futures.data() + k * kFutureFloats, state->origins[k],
                                xy + state->index[k] * api::kPackedFutureBytes);
        const RangeFlags f = api::RangeFlagsOf(range, state->scenes.data() + k * kSceneFloats);
        (*flags)[state->index[k]] = static_cast<char>(f);
        outside += f != 0;
      }
    } else if (error.ok()) {
      for (size_t k = 0; k < state->index.size(); ++k) {
        v1::SceneResult* result = response->mutable_results(state->index[k]);
        DecodeFuture(state->futures.data() + k * kFutureFloats, state->origins[k],
                     result->mutable_trajectory());
        const float* scene = state->scenes.data() + k * kSceneFloats;
        const RangeFlags f = api::RangeFlagsOf(range, scene);
        SetOutsideTrainedRange(*state->model, scene, f, result);
        outside += f != 0;
      }
    }
    if (error.ok()) metrics_->RecordOutsideTrainedRange(state->model->name, outside);
    call->Finish(ToGrpcStatus(error), response);
  };
  UnaryCall* c = call.get();
  for (int ch = 0; ch < chunks; ++ch) {
    const int first = ch * per_chunk;
    const int count = std::min(per_chunk, valid - first);
    InferenceJob job;
    job.model = state->model;
    job.scenes = state->scenes.data() + static_cast<size_t>(first) * kSceneFloats;
    job.masks = state->masks.data() + first;
    job.futures = state->futures.data() + static_cast<size_t>(first) * kFutureFloats;
    job.n = count;
    job.deadline = deadline;
    job.cancelled = [c] { return c->cancelled(); };  // the job holds `call` in `done`
    job.done = [this, chunk_done](const absl::Status& s, const JobTiming& timing) {
      metrics_->RecordQueue(Method::kBatchPredict, timing.queued);
      if (s.ok()) metrics_->RecordCompute(Method::kBatchPredict, timing.compute);
      chunk_done(s);
    };
    if (absl::Status s = queue_->Submit(std::move(job)); !s.ok()) {
      // The chunks already queued finish on their own; the ones never queued count as done.
      for (int rest = ch; rest < chunks; ++rest) chunk_done(s);
      break;
    }
  }
  return call.get();
}

grpc::ServerUnaryReactor* PredictionService::GetModelInfo(grpc::CallbackServerContext* ctx,
                                                          const grpc::ByteBuffer* raw,
                                                          grpc::ByteBuffer* raw_response) {
  std::shared_ptr<UnaryCall> call = calls_.Begin(Method::kGetModelInfo, ctx, raw_response);
  if (grpc::Status admit = Admit(*call, *ctx); !admit.ok()) {
    Finish(*call, admit);
    return call.get();
  }
  grpc::Status parsed;
  const auto* request = call->Parse<v1::GetModelInfoRequest>(*raw, &parsed);
  if (request == nullptr) {
    Finish(*call, parsed);
    return call.get();
  }
  absl::StatusOr<ModelStatus> status = registry_->Status(request->model());
  auto* response = google::protobuf::Arena::CreateMessage<v1::GetModelInfoResponse>(call->arena());
  if (status.ok()) FillModelInfo(*status, response->mutable_info());
  Finish(*call, ToGrpcStatus(status.status(), request->model()), response);
  return call.get();
}

grpc::ServerUnaryReactor* PredictionService::ListModels(grpc::CallbackServerContext* ctx,
                                                        const grpc::ByteBuffer* raw,
                                                        grpc::ByteBuffer* raw_response) {
  std::shared_ptr<UnaryCall> call = calls_.Begin(Method::kListModels, ctx, raw_response);
  if (grpc::Status admit = Admit(*call, *ctx); !admit.ok()) {
    Finish(*call, admit);
    return call.get();
  }
  grpc::Status parsed;
  if (call->Parse<v1::ListModelsRequest>(*raw, &parsed) == nullptr) {
    Finish(*call, parsed);
    return call.get();
  }
  auto* response = google::protobuf::Arena::CreateMessage<v1::ListModelsResponse>(call->arena());
  for (const ModelStatus& s : registry_->List()) FillModelInfo(s, response->add_models());
  response->set_default_model(registry_->default_name());
  Finish(*call, grpc::Status::OK, response);
  return call.get();
}

void FillModelInfo(const ModelStatus& status, v1::ModelInfo* info) {
  info->set_name(status.name);
  info->set_is_default(status.is_default);
  info->set_source_path(status.source_path);
  info->set_reloads(status.reloads);
  info->set_reload_failures(status.reload_failures);
  info->set_last_reload_error(status.last_error);
  if (!status.last_error.empty()) {
    info->set_last_reload_error_unix_ms(absl::ToUnixMillis(status.last_error_at));
  }
  if (status.current != nullptr) {
    const ServedModel& m = *status.current;
    info->set_loaded(true);
    info->set_architecture(std::string(ArchitectureName(m.model.architecture)));
    info->set_precision(std::string(PrecisionName(m.model.precision)));
    info->set_version(m.model.version);
    info->set_loaded_at_unix_ms(absl::ToUnixMillis(m.loaded_at));
    for (const auto& [k, v] : m.model.metadata) (*info->mutable_metadata())[k] = v;
  }
}

}  // namespace trajpred::server
