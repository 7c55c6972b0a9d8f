#include "server/stream_service.h"

#include <algorithm>
#include <deque>
#include <exception>
#include <mutex>
#include <utility>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "model/core/scene_layout.h"
#include "proto/codec/scene_codec.h"
#include "server/rpc_common.h"

namespace trajpred::server {
namespace {

namespace v1 = trajpred::v1;

static_assert(kStreamMaxAbsMetres == api::kMaxAbsCoordinateMetres &&
                  kStreamMaxDistanceFromEgoMetres == api::kMaxDistanceFromEgoMetres,
              "streamed frames and unary scenes accept the same coordinates");

// Frame errors waiting to be written beyond this are counted as skipped frames instead.
constexpr size_t kMaxQueuedResults = 8;
constexpr int kMaxSkippedIdsReported = 64;
constexpr char kConstantVelocity[] = "constant_velocity";

// One frame's prediction: the batch, the weights it runs on and the futures, shared by the
// (at most two) inference jobs of the frame.
struct FrameCall {
  StreamBatch batch;
  std::shared_ptr<const ServedModel> model;
  std::shared_ptr<const ServedModel> fallback;  // null: no fallback answers
  std::vector<float> futures;
  std::vector<float> fallback_futures;
  v1::FrameResult result;  // skipped frames and model already filled
  absl::Time arrived;      // when the frame was read, for the latency metric
  std::atomic<int> pending{0};
  std::mutex mu;
  absl::Status error;  // the first failed job's
  absl::Status fallback_error;
};

}  // namespace

class StreamService::Reactor final
    : public grpc::ServerBidiReactor<v1::StreamRequest, v1::FrameResult> {
 public:
  Reactor(StreamService* service, grpc::CallbackServerContext* ctx)
      : service_(service), tracks_(service->options_.tracks) {
    if (grpc::Status auth = Authorize(*ctx); !auth.ok()) {
      finished_ = true;
      Finish(auth);
      return;
    }
    if (service_->active_.fetch_add(1) >= service_->options_.max_streams) {
      service_->active_.fetch_sub(1);
      finished_ = true;
      Finish(grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                          absl::StrCat("this server takes at most ", service_->options_.max_streams,
                                       " concurrent streams (--stream_max_streams); retry later")));
      return;
    }
    counted_ = true;
    service_->metrics_->StreamOpened();
    StartRead(&request_);
  }

  void OnReadDone(bool ok) override {
    Actions actions;
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (!ok) {
        reads_done_ = true;
      } else {
        try {
          Handle();
        } catch (const std::exception& e) {
          Fail(e);
        }
        if (!ending_ && !cancelled_) actions.read = true;
      }
      Advance(&actions);
    }
    Run(actions);
  }

  void OnWriteDone(bool ok) override {
    Actions actions;
    {
      std::lock_guard<std::mutex> lock(mu_);
      writing_ = false;
      if (!ok) cancelled_ = true;  // the client is gone
      Advance(&actions);
    }
    Run(actions);
  }

  void OnCancel() override {
    Actions actions;
    {
      std::lock_guard<std::mutex> lock(mu_);
      cancelled_ = true;
      Advance(&actions);
    }
    Run(actions);
  }

  void OnDone() override {
    if (counted_) {
      service_->metrics_->StreamClosed();
      service_->active_.fetch_sub(1);
    }
    delete this;
  }

 private:
  // What to do once the lock is released: gRPC and the queue are never called under mu_.
  struct Actions {
    bool read = false;
    bool write = false;
    bool finish = false;
    grpc::Status status;
    std::shared_ptr<FrameCall> call;  // its jobs to submit
  };

  grpc::Status Authorize(const grpc::CallbackServerContext& ctx) const {
    return CheckBearerToken(ctx, service_->options_.bearer_token);
  }

  void End(grpc::StatusCode code, std::string message) {
    if (ending_) return;
    ending_ = true;
    status_ = grpc::Status(code, std::move(message));
  }

  // An exception here is a server bug, never the client's input; escaping into gRPC it would
  // leave the stream unanswered and its slot held forever (and the drain waiting for it).
  void Fail(const std::exception& e) {
    End(grpc::StatusCode::INTERNAL, absl::StrCat("the server failed on this stream: ", e.what()));
  }

  void Skip(int64_t frame_id) {
    service_->metrics_->RecordStreamFrameSkipped();
    ++skipped_;
    if (static_cast<int>(skipped_ids_.size()) < kMaxSkippedIdsReported) {
      skipped_ids_.push_back(frame_id);
    }
  }

  // The request just read, under mu_.
  void Handle() {
    const bool first = !configured_;
    configured_ = true;
    if (request_.has_config()) {
      if (!first) {
        End(grpc::StatusCode::INVALID_ARGUMENT,
            "config: a StreamConfig is only allowed as the first message of a stream");
        return;
      }
      Configure(request_.config());
      return;
    }
    if (!request_.has_frame()) {
      End(grpc::StatusCode::INVALID_ARGUMENT, "a StreamRequest holds neither config nor frame");
      return;
    }
    service_->metrics_->RecordStreamFrameReceived();
    const v1::SceneFrame& f = request_.frame();
    StreamFrameIn in;
    in.frame_id = f.frame_id();
    in.time_us = f.time_us();
    // The count is checked before anything is copied, so an absurd frame costs nothing more.
    absl::Status s = tracks_.CheckCount(in.frame_id, f.vehicles_size());
    if (s.ok()) {
      in.vehicles.reserve(f.vehicles_size());
      for (const v1::VehicleObservation& v : f.vehicles()) {
        in.vehicles.push_back({v.id(), v.lane(), v.x(), v.y()});
      }
      s = tracks_.Ingest(in);
    }
    if (!s.ok()) {
      if (outbox_.size() >= kMaxQueuedResults) {
        Skip(in.frame_id);
        return;
      }
      v1::FrameResult r;
      r.set_frame_id(in.frame_id);
      r.set_time_us(in.time_us);
      r.mutable_error()->set_code(static_cast<int>(s.code()));
      r.mutable_error()->set_message(std::string(s.message()));
      r.set_tracked_vehicles(tracks_.tracked());
      service_->metrics_->RecordStreamFrameRefused();
      outbox_.push_back(std::move(r));
      return;
    }
    if (have_pending_) Skip(pending_frame_id_);
    have_pending_ = true;
    pending_frame_id_ = in.frame_id;
    pending_arrived_ = absl::Now();
  }

  void Configure(const v1::StreamConfig& config) {
    model_name_ = config.model();
    absl::StatusOr<std::shared_ptr<const ServedModel>> model =
        service_->registry_->Get(model_name_);
    if (!model.ok() && model.status().code() == absl::StatusCode::kNotFound) {
      End(grpc::StatusCode::NOT_FOUND, absl::StrCat("config.model: ", model.status().message()));
      return;
    }
    fallback_name_ = config.fallback_model();
    if (fallback_name_.empty()) return;
    absl::StatusOr<std::shared_ptr<const ServedModel>> fallback = Fallback();
    if (!fallback.ok()) {
      End(static_cast<grpc::StatusCode>(fallback.status().code()),
          absl::StrCat("config.fallback_model: ", fallback.status().message()));
      return;
    }
    if (TraitsOf((*fallback)->model.architecture).encodes_all_slots) {
      End(grpc::StatusCode::INVALID_ARGUMENT,
          absl::StrCat("config.fallback_model: '", fallback_name_, "' is ",
                       ArchitectureName((*fallback)->model.architecture),
                       ", which needs the neighbours; a fallback must read the ego alone "
                       "(vanilla_lstm or constant_velocity)"));
    }
  }

  absl::StatusOr<std::shared_ptr<const ServedModel>> Fallback() const {
    absl::StatusOr<std::shared_ptr<const ServedModel>> m = service_->registry_->Get(fallback_name_);
    if (!m.ok() && m.status().code() == absl::StatusCode::kNotFound &&
        fallback_name_ == kConstantVelocity) {
      return service_->builtin_constant_velocity_;
    }
    return m;
  }

  // Moves the stream on as far as it can, under mu_.
  void Advance(Actions* actions) {
    if (finished_) return;
    if (cancelled_ || ending_) {
      // Nothing new starts; finish once no write or prediction is in flight.
      actions->read = false;
      if (!writing_ && !predicting_) {
        finished_ = true;
        actions->finish = true;
        actions->status = cancelled_ && !ending_ ? grpc::Status(grpc::StatusCode::CANCELLED,
                                                                "the stream was cancelled")
                                                 : status_;
      }
      return;
    }
    try {
      for (;;) {
        if (!writing_ && !outbox_.empty()) {
          writing_msg_ = std::move(outbox_.front());
          outbox_.pop_front();
          writing_ = true;
          actions->write = true;
        }
        if (predicting_ || !have_pending_ || !outbox_.empty()) break;
        if (StartPrediction(actions)) break;  // else its result went to the outbox: write it
      }
    } catch (const std::exception& e) {
      Fail(e);
      Advance(actions);  // now ending: finishes once the write in flight, if any, is done
      return;
    }
    if (!writing_ && !predicting_ && outbox_.empty() && !have_pending_ && reads_done_) {
      finished_ = true;
      actions->finish = true;
      actions->status = grpc::Status::OK;
    }
  }

  // Builds the newest frame's batch; true when jobs were queued in `actions`, false when the
  // result is already complete (in the outbox).
  bool StartPrediction(Actions* actions) {
    have_pending_ = false;
    auto call = std::make_shared<FrameCall>();
    call->arrived = pending_arrived_;
    call->batch = tracks_.Build();
    v1::FrameResult& r = call->result;
    r.set_frame_id(call->batch.frame_id);
    r.set_time_us(call->batch.time_us);
    r.set_skipped_frames(skipped_);
    for (int64_t id : skipped_ids_) r.add_skipped_frame_ids(id);
    skipped_ = 0;
    skipped_ids_.clear();
    r.set_tracked_vehicles(tracks_.tracked());
    absl::StatusOr<std::shared_ptr<const ServedModel>> model =
        service_->registry_->Get(model_name_);
    if (!model.ok()) {
      r.mutable_error()->set_code(static_cast<int>(model.status().code()));
      r.mutable_error()->set_message(
          absl::StrCat("frame ", call->batch.frame_id, ": ", model.status().message()));
      service_->metrics_->RecordStreamFrameRefused();
      outbox_.push_back(std::move(r));
      return false;
    }
    call->model = *std::move(model);
    FillModelRef(*call->model, r.mutable_model());
    if (!fallback_name_.empty() && !call->batch.ego_scene_of.empty()) {
      absl::StatusOr<std::shared_ptr<const ServedModel>> fb = Fallback();
      if (fb.ok()) call->fallback = *std::move(fb);
    }
    const int jobs = (call->batch.scene_of.empty() ? 0 : 1) + (call->fallback ? 1 : 0);
    if (jobs == 0) {
      Complete(*call);
      CountResult(*call);
      outbox_.push_back(std::move(call->result));
      return false;
    }
    call->pending.store(jobs);
    predicting_ = true;
    actions->call = std::move(call);
    return true;
  }

  // Fills the result's predictions and incomplete vehicles from the finished jobs.
  static void Complete(FrameCall& call) {
    v1::FrameResult& r = call.result;
    if (!call.error.ok()) {
      r.mutable_error()->set_code(static_cast<int>(call.error.code()));
      r.mutable_error()->set_message(
          absl::StrCat("frame ", call.batch.frame_id, ": ", call.error.message()));
      return;
    }
    const std::vector<StreamVehicleScene>& vehicles = call.batch.vehicles;
    std::vector<int> main_of(vehicles.size(), -1);
    std::vector<int> fallback_of(vehicles.size(), -1);
    for (size_t k = 0; k < call.batch.scene_of.size(); ++k) main_of[call.batch.scene_of[k]] = k;
    if (call.fallback && call.fallback_error.ok()) {
      for (size_t k = 0; k < call.batch.ego_scene_of.size(); ++k) {
        fallback_of[call.batch.ego_scene_of[k]] = k;
      }
    }
    for (size_t i = 0; i < vehicles.size(); ++i) {
      const StreamVehicleScene& v = vehicles[i];
      if (!v.complete) {
        v1::IncompleteVehicle* inc = r.add_incomplete();
        inc->set_vehicle_id(v.vehicle_id);
        inc->set_reason(v.reason);
        for (int32_t id : v.neighbour_ids) inc->add_neighbour_ids(id);
      }
      const float* future = nullptr;
      const ServedModel* model = nullptr;
      if (main_of[i] >= 0) {
        future = call.futures.data() + static_cast<size_t>(main_of[i]) * kFutureFloats;
        model = call.model.get();
      } else if (fallback_of[i] >= 0) {
        future = call.fallback_futures.data() + static_cast<size_t>(fallback_of[i]) * kFutureFloats;
        model = call.fallback.get();
      } else {
        continue;
      }
      v1::VehiclePrediction* p = r.add_predictions();
      p->set_vehicle_id(v.vehicle_id);
      api::DecodeFuture(future, api::EgoOrigin{v.origin_x, v.origin_y}, p->mutable_future());
      for (int32_t id : v.neighbour_ids) p->add_neighbour_ids(id);
      FillModelRef(*model, p->mutable_model());
      p->set_fallback(!v.complete);
    }
  }

  // A completed frame is predicted or, when its prediction failed, refused.
  void CountResult(const FrameCall& call) const {
    if (call.result.has_error()) {
      service_->metrics_->RecordStreamFrameRefused();
      return;
    }
    service_->metrics_->RecordStreamFramePredicted(static_cast<int>(call.batch.vehicles.size()),
                                                   absl::Now() - call.arrived);
  }

  // Submits a frame's jobs; called without mu_.
  void Submit(const std::shared_ptr<FrameCall>& call) {
    auto job_for = [&](std::shared_ptr<const ServedModel> model, const std::vector<float>& scenes,
                       std::vector<float>* futures, bool is_fallback) {
      const int n = static_cast<int>(scenes.size() / kSceneFloats);
      futures->resize(static_cast<size_t>(n) * kFutureFloats);
      InferenceJob job;
      job.model = std::move(model);
      job.scenes = scenes.data();
      job.futures = futures->data();
      job.n = n;
      job.cancelled = [this] {
        std::lock_guard<std::mutex> lock(mu_);
        return cancelled_;
      };
      job.done = [this, call, is_fallback](const absl::Status& s, const JobTiming&) {
        JobDone(call, is_fallback, s);
      };
      if (absl::Status s = service_->queue_->Submit(std::move(job)); !s.ok()) {
        JobDone(call, is_fallback, s);
      }
    };
    const bool has_main = !call->batch.scene_of.empty();
    const bool has_fallback = call->fallback != nullptr;
    if (has_main) job_for(call->model, call->batch.scenes, &call->futures, false);
    if (has_fallback) {
      job_for(call->fallback, call->batch.ego_scenes, &call->fallback_futures, true);
    }
  }

  void JobDone(const std::shared_ptr<FrameCall>& call, bool is_fallback, const absl::Status& s) {
    if (!s.ok()) {
      std::lock_guard<std::mutex> lock(call->mu);
      absl::Status& slot = is_fallback ? call->fallback_error : call->error;
      if (slot.ok()) slot = s;
    }
    if (call->pending.fetch_sub(1) != 1) return;
    {
      std::lock_guard<std::mutex> lock(call->mu);
      Complete(*call);
      CountResult(*call);
    }
    Actions actions;
    {
      std::lock_guard<std::mutex> lock(mu_);
      predicting_ = false;
      outbox_.push_back(std::move(call->result));
      Advance(&actions);
    }
    Run(actions);
  }

  // Submit goes last: a job failing to queue completes inline, and may finish the stream. Until
  // a frame's jobs are done the stream cannot finish, so `this` stays alive through Submit.
  void Run(Actions& actions) {
    if (actions.write) StartWrite(&writing_msg_);
    if (actions.read) StartRead(&request_);
    if (actions.finish) {
      Finish(actions.status);
      return;
    }
    if (actions.call) Submit(actions.call);
  }

  StreamService* const service_;
  bool counted_ = false;  // holds one of the service's stream slots
  std::mutex mu_;
  StreamTracks tracks_;
  v1::StreamRequest request_;    // the read buffer: only touched between StartRead and OnReadDone
  v1::FrameResult writing_msg_;  // the write buffer, while writing_
  bool configured_ = false;
  std::string model_name_;
  std::string fallback_name_;
  bool have_pending_ = false;  // the newest ingested frame awaits prediction
  int64_t pending_frame_id_ = 0;
  absl::Time pending_arrived_;
  int64_t skipped_ = 0;
  std::vector<int64_t> skipped_ids_;
  std::deque<v1::FrameResult> outbox_;
  bool predicting_ = false;
  bool writing_ = false;
  bool reads_done_ = false;
  bool cancelled_ = false;
  bool ending_ = false;
  bool finished_ = false;
  grpc::Status status_;
};

StreamService::StreamService(ModelRegistry* registry, InferenceQueue* queue, Metrics* metrics,
                             Options options)
    : registry_(registry), queue_(queue), metrics_(metrics), options_(std::move(options)) {
  auto cv = std::make_shared<ServedModel>();
  cv->name = kConstantVelocity;
  cv->source_path = "(built in)";
  cv->loaded_at = absl::Now();
  cv->model.architecture = Architecture::kConstantVelocity;
  cv->model.predictor = MakeConstantVelocityPredictor();
  cv->model.version = "builtin";
  builtin_constant_velocity_ = std::move(cv);
}

grpc::ServerBidiReactor<v1::StreamRequest, v1::FrameResult>* StreamService::StreamScene(
    grpc::CallbackServerContext* ctx) {
  return new Reactor(this, ctx);
}

}  // namespace trajpred::server
