#include "server/stream/stream_reactor.h"

#include <memory>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "server/rpc_common.h"

namespace trajpred::server {
namespace {

namespace v1 = trajpred::v1;

// Frame errors waiting to be written beyond this are counted as skipped frames instead.
constexpr size_t kMaxQueuedResults = 8;
constexpr int kMaxSkippedIdsReported = 64;

}  // namespace

StreamReactor::StreamReactor(const StreamContext* context, grpc::CallbackServerContext* ctx)
    : context_(context), tracks_(context->tracks) {
  grpc::Status admitted = CheckBearerToken(*ctx, context_->token);
  if (admitted.ok()) admitted = context_->admit(this);
  if (!admitted.ok()) {
    finished_ = true;
    Finish(admitted);
    return;
  }
  context_->metrics->StreamOpened();
  StartRead(&request_);
  // A drain that began since the admission left this stream to end here, once its first read
  // is out.
  Actions actions;
  {
    std::lock_guard<std::mutex> lock(mu_);
    started_ = true;
    if (draining_) Advance(&actions);
  }
  Run(actions);
}

void StreamReactor::OnReadDone(bool ok) {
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

void StreamReactor::OnWriteDone(bool ok) {
  Actions actions;
  {
    std::lock_guard<std::mutex> lock(mu_);
    writing_ = false;
    if (!ok) cancelled_ = true;  // the client is gone
    Advance(&actions);
  }
  Run(actions);
}

void StreamReactor::OnCancel() {
  Actions actions;
  {
    std::lock_guard<std::mutex> lock(mu_);
    cancelled_ = true;
    Advance(&actions);
  }
  Run(actions);
}

void StreamReactor::OnDone() {
  bool last_reference;
  {
    std::lock_guard<std::mutex> lock(mu_);
    done_ = true;
    last_reference = !predicting_;
  }
  // A stream ended by the drain's deadline may still have a frame computing: FrameDone then
  // deletes it.
  if (last_reference) delete this;
}

void StreamReactor::Drain(Actions* actions) {
  std::lock_guard<std::mutex> lock(mu_);
  draining_ = true;
  if (started_) Advance(actions);
}

void StreamReactor::EndNow(Actions* actions) {
  std::lock_guard<std::mutex> lock(mu_);
  draining_ = true;
  if (finished_ || !started_) return;  // the constructor ends it
  finished_ = true;
  actions->finish = true;
  actions->status = grpc::Status(grpc::StatusCode::UNAVAILABLE, kStreamDrainMessage);
}

// The frame goes last: its `done` may run inside Predict and finish the stream. Until it has run
// the stream cannot be deleted, so `this` stays alive through Predict. The stream's slot is given
// back before Finish (which happens once, and only here for an admitted stream), so that a client
// that sees the end and reconnects at once finds it free.
void StreamReactor::Run(Actions& actions) {
  if (actions.write) StartWrite(&writing_msg_);
  if (actions.read) StartRead(&request_);
  if (actions.finish) {
    context_->metrics->StreamClosed();
    context_->remove(this);
    Finish(actions.status);
    return;
  }
  if (actions.frame) context_->pipeline->Predict(*std::move(actions.frame));
}

void StreamReactor::End(grpc::StatusCode code, absl::string_view message,
                        absl::string_view client_text) {
  if (ending_) return;
  ending_ = true;
  // grpc::StatusCode and absl::StatusCode number the codes alike.
  status_ = ToGrpcStatus(absl::Status(static_cast<absl::StatusCode>(code), message), client_text);
}

// An exception here is a server bug, never the client's input; escaping into gRPC it would leave
// the stream unanswered and its slot held forever (and the drain waiting for it).
void StreamReactor::Fail(const std::exception& e) {
  End(grpc::StatusCode::INTERNAL, absl::StrCat("the server failed on this stream: ", e.what()));
}

void StreamReactor::Skip(int64_t frame_id) {
  context_->metrics->RecordStreamFrameSkipped();
  ++skipped_;
  if (static_cast<int>(skipped_ids_.size()) < kMaxSkippedIdsReported) {
    skipped_ids_.push_back(frame_id);
  }
}

// The request just read, under mu_.
void StreamReactor::Handle() {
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
  context_->metrics->RecordStreamFrameReceived();
  StreamFrameIn in;
  absl::Status s = api::DecodeFrame(request_.frame(), context_->tracks.max_vehicles, &in);
  if (s.ok()) s = tracks_.Ingest(in);
  if (!s.ok()) {
    if (outbox_.size() >= kMaxQueuedResults) {
      Skip(in.frame_id);
      return;
    }
    v1::FrameResult r;
    r.set_frame_id(in.frame_id);
    r.set_time_us(in.time_us);
    api::SetFrameError(s, &r);
    r.set_tracked_vehicles(tracks_.tracked());
    context_->metrics->RecordStreamFrameRefused();
    outbox_.push_back(std::move(r));
    return;
  }
  if (have_pending_) Skip(pending_frame_id_);
  have_pending_ = true;
  pending_frame_id_ = in.frame_id;
  pending_arrived_ = absl::Now();
}

void StreamReactor::Configure(const v1::StreamConfig& config) {
  model_name_ = config.model();
  form_ = {config.packed_results(), config.packed_incomplete()};
  absl::StatusOr<std::shared_ptr<const ServedModel>> model = context_->registry->Get(model_name_);
  if (!model.ok() && model.status().code() == absl::StatusCode::kNotFound) {
    End(grpc::StatusCode::NOT_FOUND, absl::StrCat("config.model: ", model.status().message()),
        model_name_);
    return;
  }
  fallback_name_ = config.fallback_model();
  if (fallback_name_.empty()) return;
  absl::StatusOr<std::shared_ptr<const ServedModel>> fallback =
      context_->registry->GetOrBuiltIn(fallback_name_);
  if (!fallback.ok()) {
    End(static_cast<grpc::StatusCode>(fallback.status().code()),
        absl::StrCat("config.fallback_model: ", fallback.status().message()), fallback_name_);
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

// Moves the stream on as far as it can, under mu_.
void StreamReactor::Advance(Actions* actions) {
  if (finished_) return;
  if (cancelled_ || ending_) {
    // Nothing new starts; finish once no write or prediction is in flight.
    actions->read = false;
    if (!writing_ && !predicting_) {
      finished_ = true;
      actions->finish = true;
      actions->status = cancelled_ && !ending_
                            ? grpc::Status(grpc::StatusCode::CANCELLED, "the stream was cancelled")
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
    // Draining, a frame that arrived after the last answer is not predicted: the client resends
    // it to the server it reconnects to.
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

// Takes the newest frame's snapshot; true when it is to be predicted (in `actions`), false when
// its result is already complete (in the outbox).
bool StreamReactor::StartPrediction(Actions* actions) {
  have_pending_ = false;
  StreamFrame frame;
  frame.snapshot = tracks_.Snapshot();
  frame.form = form_;
  frame.arrived = pending_arrived_;
  v1::FrameResult& r = frame.result;
  r.set_frame_id(frame.snapshot.frame_id);
  r.set_time_us(frame.snapshot.time_us);
  r.set_skipped_frames(skipped_);
  for (int64_t id : skipped_ids_) r.add_skipped_frame_ids(id);
  skipped_ = 0;
  skipped_ids_.clear();
  r.set_tracked_vehicles(tracks_.tracked());
  absl::StatusOr<std::shared_ptr<const ServedModel>> model = context_->registry->Get(model_name_);
  if (!model.ok()) {
    api::SetFrameError(
        absl::Status(model.status().code(), absl::StrCat("frame ", frame.snapshot.frame_id, ": ",
                                                         model.status().message())),
        &r);
    context_->metrics->RecordStreamFrameRefused();
    outbox_.push_back(std::move(r));
    return false;
  }
  frame.model = *std::move(model);
  FillModelRef(*frame.model, r.mutable_model());
  if (!fallback_name_.empty()) {
    absl::StatusOr<std::shared_ptr<const ServedModel>> fallback =
        context_->registry->GetOrBuiltIn(fallback_name_);
    if (fallback.ok()) frame.fallback = *std::move(fallback);
  }
  frame.cancelled = [this] {
    std::lock_guard<std::mutex> lock(mu_);
    return cancelled_ || finished_;
  };
  frame.done = [this](v1::FrameResult result) { FrameDone(std::move(result)); };
  predicting_ = true;
  actions->frame = std::move(frame);
  return true;
}

// The pipeline's answer to the frame in flight: it goes to the outbox.
void StreamReactor::FrameDone(v1::FrameResult result) {
  Actions actions;
  bool last_reference;
  {
    std::lock_guard<std::mutex> lock(mu_);
    predicting_ = false;
    if (!finished_) outbox_.push_back(std::move(result));
    Advance(&actions);
    last_reference = done_;
  }
  Run(actions);
  if (last_reference) delete this;
}

}  // namespace trajpred::server
