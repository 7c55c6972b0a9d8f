#include "server/stream_service.h"

#include <algorithm>
#include <chrono>
#include <deque>
#include <exception>
#include <mutex>
#include <optional>
#include <utility>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "model/core/scene_layout.h"
#include "proto/codec/scene_codec.h"
#include "server/event_log.h"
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

// One frame's prediction: its snapshot, then its batch, the weights it runs on and the futures,
// shared by the frame's inference jobs (its chunks and the fallback's).
struct FrameCall {
  StreamSnapshot snapshot;  // released once the batch is built
  StreamBatch batch;
  std::shared_ptr<const ServedModel> model;
  std::shared_ptr<const ServedModel> fallback;  // null: no fallback answers
  std::vector<float> futures;
  std::vector<float> fallback_futures;
  v1::FrameResult result;          // skipped frames and model already filled
  absl::Time arrived;              // when the frame was read, for the latency metric
  bool packed = false;             // answer in result.packed_predictions
  bool packed_incomplete = false;  // answer in result.packed_incomplete
  int chunk_scenes = 0;
  int chunks = 0;
  std::atomic<int> pending{0};  // jobs not done yet, submitted or not
  std::mutex mu;
  absl::Status error;  // the first failed job's
  absl::Status fallback_error;
};

}  // namespace

class StreamService::Reactor final
    : public grpc::ServerBidiReactor<v1::StreamRequest, v1::FrameResult> {
 public:
  // What to do once the lock is released: gRPC and the queue are never called under mu_.
  struct Actions {
    bool read = false;
    bool write = false;
    bool finish = false;
    grpc::Status status;
    std::shared_ptr<FrameCall> call;  // its batch to build and jobs to submit
    bool any() const { return read || write || finish || call != nullptr; }
  };
  Reactor(StreamService* service, grpc::CallbackServerContext* ctx)
      : service_(service), tracks_(service->options_.tracks) {
    if (grpc::Status auth = Authorize(*ctx); !auth.ok()) {
      finished_ = true;
      Finish(auth);
      return;
    }
    if (grpc::Status admitted = service_->Admit(this); !admitted.ok()) {
      finished_ = true;
      Finish(admitted);
      return;
    }
    counted_ = true;
    service_->metrics_->StreamOpened();
    StartRead(&request_);
    // A drain that began since Admit left this stream to end here, once its first read is out.
    Actions actions;
    {
      std::lock_guard<std::mutex> lock(mu_);
      started_ = true;
      if (draining_) Advance(&actions);
    }
    Run(actions);
  }

  void OnReadDone(bool ok) override {
    Actions actions;
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (!ok) {
        reads_done_ = true;
      } else if (!draining_) {
        try {
          Handle();
        } catch (const std::exception& e) {
          Fail(e);
        }
        if (!ending_ && !cancelled_ && !draining_) actions.read = true;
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
    bool last_reference;
    {
      std::lock_guard<std::mutex> lock(mu_);
      done_ = true;
      last_reference = !predicting_;
    }
    if (counted_) {
      service_->metrics_->StreamClosed();
      service_->Remove(this);
    }
    // A stream ended by the drain's deadline may still have a frame computing: FrameDone then
    // deletes it.
    if (last_reference) delete this;
  }

  // The drain: no more frames are taken; ends UNAVAILABLE once the frame in flight is answered.
  // Under the service's lock.
  void Drain(Actions* actions) {
    std::lock_guard<std::mutex> lock(mu_);
    draining_ = true;
    if (started_) Advance(actions);
  }

  // The drain's deadline: ends the stream now, whatever is in flight. Under the service's lock.
  void EndNow(Actions* actions) {
    std::lock_guard<std::mutex> lock(mu_);
    draining_ = true;
    if (finished_ || !started_) return;  // the constructor ends it
    finished_ = true;
    actions->finish = true;
    actions->status = grpc::Status(grpc::StatusCode::UNAVAILABLE, kStreamDrainMessage);
  }

  // Submit goes last: a job failing to queue completes inline, and may finish the stream. Until
  // a frame's jobs are done the stream cannot be deleted, so `this` stays alive through Submit.
  void Run(Actions& actions) {
    if (actions.write) StartWrite(&writing_msg_);
    if (actions.read) StartRead(&request_);
    if (actions.finish) {
      Finish(actions.status);
      return;
    }
    if (actions.call) Dispatch(actions.call);
  }

 private:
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
    const bool packed = f.has_packed_vehicles();
    absl::Status s;
    if (packed && f.vehicles_size() > 0) {
      s = absl::InvalidArgumentError(
          absl::StrCat("frame ", in.frame_id, ": set vehicles or packed_vehicles, not both"));
    } else if (packed) {
      s = api::CheckPackedVehicles(f.packed_vehicles(),
                                   absl::StrCat("frame ", in.frame_id, ": packed_vehicles"));
    }
    const int n = packed ? f.packed_vehicles().count() : f.vehicles_size();
    if (s.ok()) s = tracks_.CheckCount(in.frame_id, n);
    if (s.ok()) {
      in.vehicles.reserve(n);
      if (packed) {
        for (int i = 0; i < n; ++i) {
          const api::PackedVehicle v = api::PackedVehicleAt(f.packed_vehicles(), i);
          in.vehicles.push_back({v.id, v.lane, v.x, v.y});
        }
      } else {
        for (const v1::VehicleObservation& v : f.vehicles()) {
          in.vehicles.push_back({v.id(), v.lane(), v.x(), v.y()});
        }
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
    packed_results_ = config.packed_results();
    packed_incomplete_ = config.packed_incomplete();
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
        if (predicting_ || !have_pending_ || !outbox_.empty() || draining_) break;
        if (StartPrediction(actions)) break;  // else its result went to the outbox: write it
      }
    } catch (const std::exception& e) {
      Fail(e);
      Advance(actions);  // now ending: finishes once the write in flight, if any, is done
      return;
    }
    if (!writing_ && !predicting_ && outbox_.empty()) {
      // Draining, a frame that arrived after the last answer is not predicted: the client
      // resends it to the server it reconnects to.
      if (draining_) {
        finished_ = true;
        actions->finish = true;
        actions->status = grpc::Status(grpc::StatusCode::UNAVAILABLE, kStreamDrainMessage);
      } else if (!have_pending_ && reads_done_) {
        finished_ = true;
        actions->finish = true;
        actions->status = grpc::Status::OK;
      }
    }
  }

  // Takes the newest frame's snapshot; true when its batch is to be built (in `actions`), false
  // when the result is already complete (in the outbox).
  bool StartPrediction(Actions* actions) {
    have_pending_ = false;
    auto call = std::make_shared<FrameCall>();
    call->arrived = pending_arrived_;
    call->packed = packed_results_;
    call->packed_incomplete = packed_incomplete_;
    call->snapshot = tracks_.Snapshot();
    v1::FrameResult& r = call->result;
    r.set_frame_id(call->snapshot.frame_id);
    r.set_time_us(call->snapshot.time_us);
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
          absl::StrCat("frame ", call->snapshot.frame_id, ": ", model.status().message()));
      service_->metrics_->RecordStreamFrameRefused();
      outbox_.push_back(std::move(r));
      return false;
    }
    call->model = *std::move(model);
    FillModelRef(*call->model, r.mutable_model());
    if (!fallback_name_.empty()) {
      absl::StatusOr<std::shared_ptr<const ServedModel>> fb = Fallback();
      if (fb.ok()) call->fallback = *std::move(fb);
    }
    predicting_ = true;
    actions->call = std::move(call);
    return true;
  }

  // Hands the frame to the StreamWorkers; called without mu_.
  void Dispatch(const std::shared_ptr<FrameCall>& call) {
    if (!service_->workers_.Run([this, call] { BuildAndSubmit(call); })) {
      call->error = absl::UnavailableError(kStreamDrainMessage);
      FrameDone(call);
    }
  }

  // On a StreamWorkers thread: the neighbour search and the scenes, then the first jobs.
  void BuildAndSubmit(const std::shared_ptr<FrameCall>& call) {
    try {
      call->batch = BuildStreamBatch(call->snapshot);
    } catch (const std::exception& e) {
      call->error =
          absl::InternalError(absl::StrCat("the server failed on this frame: ", e.what()));
      FrameDone(call);
      return;
    }
    call->snapshot = StreamSnapshot();
    const int n = static_cast<int>(call->batch.scene_of.size());
    call->futures.resize(static_cast<size_t>(n) * kFutureFloats);
    call->chunk_scenes = std::max(1, service_->options_.chunk_scenes);
    call->chunks = (n + call->chunk_scenes - 1) / call->chunk_scenes;
    if (call->batch.ego_scene_of.empty()) call->fallback.reset();
    const bool has_fallback = call->fallback != nullptr;
    call->pending.store(call->chunks + (has_fallback ? 1 : 0));
    if (call->pending.load() == 0) {
      FrameDone(call);
      return;
    }
    // The service runs at most one chunk per inference worker at a time, over all streams: a
    // frame uses every core, and a unary call queued meanwhile waits for one chunk per worker at
    // most, not for whole frames.
    for (int k = 0; k < call->chunks; ++k) {
      service_->QueueChunk([this, call, k] { SubmitChunk(call, k); });
    }
    if (has_fallback) {
      const int m = static_cast<int>(call->batch.ego_scene_of.size());
      call->fallback_futures.resize(static_cast<size_t>(m) * kFutureFloats);
      Submit(call, call->fallback, call->batch.ego_scenes.data(), call->fallback_futures.data(), m,
             /*is_fallback=*/true);
    }
  }

  void SubmitChunk(const std::shared_ptr<FrameCall>& call, int k) {
    const size_t first = static_cast<size_t>(k) * call->chunk_scenes;
    const int n =
        static_cast<int>(std::min<size_t>(call->chunk_scenes, call->batch.scene_of.size() - first));
    Submit(call, call->model, call->batch.scenes.data() + first * kSceneFloats,
           call->futures.data() + first * kFutureFloats, n, /*is_fallback=*/false);
  }

  void Submit(const std::shared_ptr<FrameCall>& call, std::shared_ptr<const ServedModel> model,
              const float* scenes, float* futures, int n, bool is_fallback) {
    InferenceJob job;
    job.model = std::move(model);
    job.scenes = scenes;
    job.futures = futures;
    job.n = n;
    job.cancelled = [this] {
      std::lock_guard<std::mutex> lock(mu_);
      return cancelled_ || finished_;
    };
    job.done = [this, call, is_fallback](const absl::Status& s, const JobTiming&) {
      JobDone(call, is_fallback, s);
    };
    if (absl::Status s = service_->queue_->Submit(std::move(job)); !s.ok()) {
      JobDone(call, is_fallback, s);
    }
  }

  // Fills the result's predictions and incomplete vehicles from the finished jobs.
  static void Complete(FrameCall& call) {
    v1::FrameResult& r = call.result;
    if (!call.error.ok()) {
      r.mutable_error()->set_code(static_cast<int>(call.error.code()));
      r.mutable_error()->set_message(
          absl::StrCat("frame ", r.frame_id(), ": ", call.error.message()));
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
    v1::PackedPredictions* packed = call.packed ? r.mutable_packed_predictions() : nullptr;
    if (packed) {
      packed->mutable_vehicle_ids()->reserve(vehicles.size() * sizeof(int32_t));
      packed->mutable_futures()->reserve(vehicles.size() * api::kPackedFutureBytes);
      packed->mutable_neighbour_ids()->reserve(vehicles.size() * kSlots * sizeof(int32_t));
      packed->mutable_fallback()->reserve(vehicles.size());
    }
    std::optional<api::PackedIncompleteWriter> packed_incomplete;
    if (call.packed_incomplete) packed_incomplete.emplace(r.mutable_packed_incomplete());
    for (size_t i = 0; i < vehicles.size(); ++i) {
      const StreamVehicleScene& v = vehicles[i];
      if (!v.complete && packed_incomplete) {
        packed_incomplete->Append(v.vehicle_id, v.neighbour_ids.data(), v.reason);
      } else if (!v.complete) {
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
      const api::EgoOrigin origin{v.origin_x, v.origin_y};
      if (packed) {
        api::AppendPackedPrediction(v.vehicle_id, future, origin, v.neighbour_ids.data(),
                                    !v.complete, packed);
        if (!v.complete && !packed->has_fallback_model()) {
          FillModelRef(*model, packed->mutable_fallback_model());
        }
        continue;
      }
      v1::VehiclePrediction* p = r.add_predictions();
      p->set_vehicle_id(v.vehicle_id);
      api::DecodeFuture(future, origin, p->mutable_future());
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

  void JobDone(const std::shared_ptr<FrameCall>& call, bool is_fallback, const absl::Status& s) {
    if (!s.ok()) {
      std::lock_guard<std::mutex> lock(call->mu);
      absl::Status& slot = is_fallback ? call->fallback_error : call->error;
      if (slot.ok()) slot = s;
    }
    if (!is_fallback) service_->ReleaseChunk();
    if (call->pending.fetch_sub(1) == 1) FrameDone(call);
  }

  // Every job of the frame is done (or none was needed): its result goes to the outbox.
  void FrameDone(const std::shared_ptr<FrameCall>& call) {
    {
      std::lock_guard<std::mutex> lock(call->mu);
      try {
        Complete(*call);
      } catch (const std::exception& e) {
        const int64_t frame_id = call->result.frame_id();
        call->result.Clear();
        call->result.set_frame_id(frame_id);
        call->result.mutable_error()->set_code(static_cast<int>(absl::StatusCode::kInternal));
        call->result.mutable_error()->set_message(
            absl::StrCat("frame ", frame_id, ": the server failed: ", e.what()));
      }
      CountResult(*call);
    }
    Actions actions;
    bool last_reference;
    {
      std::lock_guard<std::mutex> lock(mu_);
      predicting_ = false;
      if (!finished_) outbox_.push_back(std::move(call->result));
      Advance(&actions);
      last_reference = done_;
    }
    Run(actions);
    if (last_reference) delete this;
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
  bool packed_results_ = false;
  bool packed_incomplete_ = false;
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
  bool started_ = false;  // the constructor is done: the drain may finish the stream
  bool draining_ = false;
  bool done_ = false;  // OnDone has run: the last of the frame's jobs deletes the reactor
  grpc::Status status_;
};

StreamService::StreamService(ModelRegistry* registry, InferenceQueue* queue, Metrics* metrics,
                             Options options)
    : registry_(registry),
      queue_(queue),
      metrics_(metrics),
      options_(std::move(options)),
      inference_workers_(std::max(1, queue->options().workers)),
      workers_(inference_workers_) {
  auto cv = std::make_shared<ServedModel>();
  cv->name = kConstantVelocity;
  cv->source_path = "(built in)";
  cv->loaded_at = absl::Now();
  cv->model.architecture = Architecture::kConstantVelocity;
  cv->model.predictor = MakeConstantVelocityPredictor();
  cv->model.version = "builtin";
  builtin_constant_velocity_ = std::move(cv);
}

StreamService::~StreamService() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopping_ = true;
  }
  changed_.notify_all();
  if (straggler_thread_.joinable()) straggler_thread_.join();
  workers_.Stop();
}

grpc::ServerBidiReactor<v1::StreamRequest, v1::FrameResult>* StreamService::StreamScene(
    grpc::CallbackServerContext* ctx) {
  return new Reactor(this, ctx);
}

grpc::Status StreamService::Admit(Reactor* reactor) {
  std::lock_guard<std::mutex> lock(mu_);
  if (draining_) {
    ++drain_.refused;
    return grpc::Status(grpc::StatusCode::UNAVAILABLE, kStreamDrainMessage);
  }
  if (static_cast<int>(reactors_.size()) >= options_.max_streams) {
    return grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                        absl::StrCat("this server takes at most ", options_.max_streams,
                                     " concurrent streams (--stream_max_streams); retry later"));
  }
  reactors_.insert(reactor);
  return grpc::Status::OK;
}

void StreamService::Remove(Reactor* reactor) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    reactors_.erase(reactor);
    if (draining_) ++drain_.ended;
  }
  changed_.notify_all();
}

void StreamService::Drain(absl::Time deadline) {
  std::vector<std::pair<Reactor*, Reactor::Actions>> due;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (draining_) return;
    draining_ = true;
    drain_.open_at_start = static_cast<int>(reactors_.size());
    for (Reactor* r : reactors_) {
      Reactor::Actions actions;
      r->Drain(&actions);
      if (actions.any()) due.emplace_back(r, std::move(actions));
    }
  }
  // A reactor with actions to run has not finished, so it is alive until they have run.
  for (auto& [r, actions] : due) r->Run(actions);
  // Ahead of gRPC cancelling the calls at `deadline`: a tenth of the time left, at most 1 s.
  const absl::Duration left = std::max(absl::ZeroDuration(), deadline - absl::Now());
  const absl::Time when = deadline - std::min(absl::Seconds(1), left / 10);
  straggler_thread_ = std::thread([this, when] { EndStragglersAt(when); });
}

void StreamService::EndStragglersAt(absl::Time when) {
  std::vector<std::pair<Reactor*, Reactor::Actions>> due;
  {
    std::unique_lock<std::mutex> lock(mu_);
    const auto until =
        std::chrono::system_clock::now() +
        absl::ToChronoMicroseconds(std::max(absl::ZeroDuration(), when - absl::Now()));
    changed_.wait_until(lock, until, [this] { return reactors_.empty() || stopping_; });
    for (Reactor* r : reactors_) {
      Reactor::Actions actions;
      r->EndNow(&actions);
      if (actions.any()) due.emplace_back(r, std::move(actions));
    }
  }
  if (!due.empty()) {
    LogEvent("streams_ended_at_deadline", {{"streams", absl::StrCat(due.size())}});
  }
  for (auto& [r, actions] : due) r->Run(actions);
}

void StreamService::QueueChunk(std::function<void()> submit) {
  {
    std::lock_guard<std::mutex> lock(chunk_mu_);
    waiting_chunks_.push_back(std::move(submit));
  }
  PumpChunks();
}

void StreamService::ReleaseChunk() {
  {
    std::lock_guard<std::mutex> lock(chunk_mu_);
    --running_chunks_;
  }
  PumpChunks();
}

void StreamService::PumpChunks() {
  // A chunk refused by the queue is done inside its submit, which releases its slot and pumps
  // again: that nested call leaves the work to this loop instead of recursing once per chunk.
  thread_local bool pumping = false;
  if (pumping) return;
  pumping = true;
  for (;;) {
    std::function<void()> submit;
    {
      std::lock_guard<std::mutex> lock(chunk_mu_);
      if (waiting_chunks_.empty() || running_chunks_ >= inference_workers_) break;
      submit = std::move(waiting_chunks_.front());
      waiting_chunks_.pop_front();
      ++running_chunks_;
    }
    submit();
  }
  pumping = false;
}

int StreamService::open_streams() const {
  std::lock_guard<std::mutex> lock(mu_);
  return static_cast<int>(reactors_.size());
}

StreamService::DrainCounts StreamService::drain_counts() const {
  std::lock_guard<std::mutex> lock(mu_);
  return drain_;
}

}  // namespace trajpred::server
