#include "server/prediction_service.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <mutex>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "model/core/scene_layout.h"
#include "proto/codec/scene_codec.h"
#include "server/rpc_common.h"

namespace trajpred::server {
namespace {

namespace v1 = trajpred::v1;
using api::DecodeFuture;
using api::EgoOrigin;
using api::EncodeScene;
using api::SceneProblem;

grpc::Status ToGrpc(const absl::Status& s) {
  if (s.ok()) return grpc::Status::OK;
  return grpc::Status(static_cast<grpc::StatusCode>(s.code()), std::string(s.message()));
}

absl::Time DeadlineOf(const grpc::CallbackServerContext& ctx) {
  const auto deadline = ctx.deadline();
  if (deadline == std::chrono::system_clock::time_point::max()) return absl::InfiniteFuture();
  return absl::FromChrono(deadline);
}

struct PredictCall {
  absl::Time start;
  std::shared_ptr<const ServedModel> model;
  EgoOrigin origin;
  float scene[kSceneFloats];
  float future[kFutureFloats];
};

struct BatchCall {
  absl::Time start;
  std::shared_ptr<const ServedModel> model;
  std::vector<float> scenes;
  std::vector<float> futures;
  std::vector<EgoOrigin> origins;
  std::vector<int> index;  // request index of each packed scene
  std::atomic<int> pending{0};
  std::mutex mu;
  absl::Status error;  // guarded by mu
};

}  // namespace

PredictionService::PredictionService(ModelRegistry* registry, InferenceQueue* queue,
                                     Metrics* metrics, Options options)
    : registry_(registry), queue_(queue), metrics_(metrics), options_(std::move(options)) {
  SetMessageAllocatorFor_Predict(&predict_arena_);
  SetMessageAllocatorFor_BatchPredict(&batch_arena_);
}

grpc::Status PredictionService::Authorize(const grpc::CallbackServerContext& ctx) const {
  return CheckBearerToken(ctx, options_.bearer_token);
}

void PredictionService::Finish(grpc::ServerUnaryReactor* reactor, Method method, absl::Time start,
                               const grpc::Status& status) {
  metrics_->RecordRequest(method, status.error_code(), absl::Now() - start);
  finished_.fetch_add(1);
  reactor->Finish(status);
}

grpc::ServerUnaryReactor* PredictionService::Predict(grpc::CallbackServerContext* ctx,
                                                     const v1::PredictRequest* request,
                                                     v1::PredictResponse* response) {
  auto call = std::make_shared<PredictCall>();
  call->start = absl::Now();
  grpc::ServerUnaryReactor* reactor = ctx->DefaultReactor();
  started_.fetch_add(1);
  if (grpc::Status auth = Authorize(*ctx); !auth.ok()) {
    Finish(reactor, Method::kPredict, call->start, auth);
    return reactor;
  }
  absl::StatusOr<std::shared_ptr<const ServedModel>> model = registry_->Get(request->model());
  if (!model.ok()) {
    Finish(reactor, Method::kPredict, call->start, ToGrpc(model.status()));
    return reactor;
  }
  call->model = *std::move(model);
  if (std::optional<SceneProblem> problem =
          EncodeScene(request->scene(), "scene", call->scene, &call->origin)) {
    Finish(reactor, Method::kPredict, call->start,
           grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, problem->message));
    return reactor;
  }
  InferenceJob job;
  job.model = call->model;
  job.scenes = call->scene;
  job.futures = call->future;
  job.n = 1;
  job.may_run_inline = true;
  job.deadline = DeadlineOf(*ctx);
  if (job.deadline <= call->start) {
    Finish(reactor, Method::kPredict, call->start,
           grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED, "the deadline had passed on arrival"));
    return reactor;
  }
  job.cancelled = [ctx] { return ctx->IsCancelled(); };
  job.done = [this, call, reactor, response](const absl::Status& s, const JobTiming& timing) {
    metrics_->RecordQueue(Method::kPredict, timing.queued);
    if (s.ok()) {
      metrics_->RecordCompute(Method::kPredict, timing.compute);
      DecodeFuture(call->future, call->origin, response->mutable_trajectory());
      FillModelRef(*call->model, response->mutable_model());
    }
    Finish(reactor, Method::kPredict, call->start, ToGrpc(s));
  };
  if (absl::Status s = queue_->Submit(std::move(job)); !s.ok()) {
    Finish(reactor, Method::kPredict, call->start, ToGrpc(s));
  }
  return reactor;
}

grpc::ServerUnaryReactor* PredictionService::BatchPredict(grpc::CallbackServerContext* ctx,
                                                          const v1::BatchPredictRequest* request,
                                                          v1::BatchPredictResponse* response) {
  auto call = std::make_shared<BatchCall>();
  call->start = absl::Now();
  grpc::ServerUnaryReactor* reactor = ctx->DefaultReactor();
  started_.fetch_add(1);
  if (grpc::Status auth = Authorize(*ctx); !auth.ok()) {
    Finish(reactor, Method::kBatchPredict, call->start, auth);
    return reactor;
  }
  const int n = request->scenes_size();
  if (n > options_.max_batch_scenes) {
    Finish(reactor, Method::kBatchPredict, call->start,
           grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                        absl::StrCat("scenes: ", n, " scenes is more than this server's limit of ",
                                     options_.max_batch_scenes, " per call (--max_batch_scenes)")));
    return reactor;
  }
  absl::StatusOr<std::shared_ptr<const ServedModel>> model = registry_->Get(request->model());
  if (!model.ok()) {
    Finish(reactor, Method::kBatchPredict, call->start, ToGrpc(model.status()));
    return reactor;
  }
  call->model = *std::move(model);
  FillModelRef(*call->model, response->mutable_model());
  call->scenes.resize(static_cast<size_t>(n) * kSceneFloats);
  call->origins.reserve(n);
  call->index.reserve(n);
  response->mutable_results()->Reserve(n);
  for (int i = 0; i < n; ++i) {
    v1::SceneResult* result = response->add_results();
    EgoOrigin origin;
    float* out = call->scenes.data() + call->index.size() * kSceneFloats;
    if (std::optional<SceneProblem> problem =
            EncodeScene(request->scenes(i), absl::StrCat("scenes[", i, "]"), out, &origin)) {
      v1::SceneError* error = result->mutable_error();
      error->set_code(static_cast<int>(grpc::StatusCode::INVALID_ARGUMENT));
      error->set_message(problem->message);
      error->set_slot(problem->slot);
      error->set_point(problem->point);
      continue;
    }
    call->origins.push_back(origin);
    call->index.push_back(i);
  }
  const int valid = static_cast<int>(call->index.size());
  if (valid == 0) {
    Finish(reactor, Method::kBatchPredict, call->start, grpc::Status::OK);
    return reactor;
  }
  call->scenes.resize(static_cast<size_t>(valid) * kSceneFloats);
  call->futures.resize(static_cast<size_t>(valid) * kFutureFloats);
  const absl::Time deadline = DeadlineOf(*ctx);
  if (deadline <= call->start) {
    Finish(reactor, Method::kBatchPredict, call->start,
           grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED, "the deadline had passed on arrival"));
    return reactor;
  }
  // One chunk per worker, so a large batch uses every core; small batches stay whole.
  const int workers = std::max(1, queue_->options().workers);
  const int chunks =
      std::clamp((valid + options_.min_chunk_scenes - 1) / options_.min_chunk_scenes, 1, workers);
  const int per_chunk = (valid + chunks - 1) / chunks;
  call->pending.store(chunks);
  auto chunk_done = [this, call, reactor, response](const absl::Status& s) {
    if (!s.ok()) {
      std::lock_guard<std::mutex> lock(call->mu);
      if (call->error.ok()) call->error = s;
    }
    if (call->pending.fetch_sub(1) != 1) return;
    absl::Status error;
    {
      std::lock_guard<std::mutex> lock(call->mu);
      error = call->error;
    }
    if (error.ok()) {
      for (size_t k = 0; k < call->index.size(); ++k) {
        DecodeFuture(call->futures.data() + k * kFutureFloats, call->origins[k],
                     response->mutable_results(call->index[k])->mutable_trajectory());
      }
    }
    Finish(reactor, Method::kBatchPredict, call->start, ToGrpc(error));
  };
  for (int c = 0; c < chunks; ++c) {
    const int first = c * per_chunk;
    const int count = std::min(per_chunk, valid - first);
    InferenceJob job;
    job.model = call->model;
    job.scenes = call->scenes.data() + static_cast<size_t>(first) * kSceneFloats;
    job.futures = call->futures.data() + static_cast<size_t>(first) * kFutureFloats;
    job.n = count;
    job.deadline = deadline;
    job.cancelled = [ctx] { return ctx->IsCancelled(); };
    job.done = [this, chunk_done](const absl::Status& s, const JobTiming& timing) {
      metrics_->RecordQueue(Method::kBatchPredict, timing.queued);
      if (s.ok()) metrics_->RecordCompute(Method::kBatchPredict, timing.compute);
      chunk_done(s);
    };
    if (absl::Status s = queue_->Submit(std::move(job)); !s.ok()) {
      // The chunks already queued finish on their own; the ones never queued count as done.
      for (int rest = c; rest < chunks; ++rest) chunk_done(s);
      break;
    }
  }
  return reactor;
}

grpc::ServerUnaryReactor* PredictionService::GetModelInfo(grpc::CallbackServerContext* ctx,
                                                          const v1::GetModelInfoRequest* request,
                                                          v1::GetModelInfoResponse* response) {
  const absl::Time start = absl::Now();
  grpc::ServerUnaryReactor* reactor = ctx->DefaultReactor();
  started_.fetch_add(1);
  if (grpc::Status auth = Authorize(*ctx); !auth.ok()) {
    Finish(reactor, Method::kGetModelInfo, start, auth);
    return reactor;
  }
  absl::StatusOr<ModelStatus> status = registry_->Status(request->model());
  if (status.ok()) FillModelInfo(*status, response->mutable_info());
  Finish(reactor, Method::kGetModelInfo, start, ToGrpc(status.status()));
  return reactor;
}

grpc::ServerUnaryReactor* PredictionService::ListModels(grpc::CallbackServerContext* ctx,
                                                        const v1::ListModelsRequest*,
                                                        v1::ListModelsResponse* response) {
  const absl::Time start = absl::Now();
  grpc::ServerUnaryReactor* reactor = ctx->DefaultReactor();
  started_.fetch_add(1);
  if (grpc::Status auth = Authorize(*ctx); !auth.ok()) {
    Finish(reactor, Method::kListModels, start, auth);
    return reactor;
  }
  for (const ModelStatus& s : registry_->List()) FillModelInfo(s, response->add_models());
  response->set_default_model(registry_->default_name());
  Finish(reactor, Method::kListModels, start, grpc::Status::OK);
  return reactor;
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
    info->set_version(m.model.version);
    info->set_loaded_at_unix_ms(absl::ToUnixMillis(m.loaded_at));
    for (const auto& [k, v] : m.model.metadata) (*info->mutable_metadata())[k] = v;
  }
}

}  // namespace trajpred::server
