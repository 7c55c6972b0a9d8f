#include "client/replay_stream.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <thread>
#include <utility>

#include "absl/strings/str_cat.h"
#include "client/connection.h"
#include "client/replay_frames.h"
#include "proto/codec/stream_codec.h"
#include "trajpred/v1/stream.grpc.pb.h"

namespace trajpred::client {
namespace {

namespace v1 = trajpred::v1;
using Clock = std::chrono::steady_clock;

// How long a reconnect waits for a replica of the target to be ready.
constexpr auto kReconnectWait = std::chrono::seconds(10);
// How long one replica of several is given to connect before the next one is tried.
constexpr auto kPickWait = std::chrono::milliseconds(200);

// What one stream did.
struct Pass {
  bool configured = false;  // its config was written
  grpc::Status status;
  int64_t sent_upto = 0;  // the newest frame written to it
  int64_t answered = 0;   // the newest frame with a result on it
  bool got_result = false;
};

class StreamReplayer {
 public:
  StreamReplayer(const StreamTarget& target, const std::function<v1::SceneFrame(int32_t)>& frame,
                 const StreamReplayOptions& options, StreamSink* sink)
      : target_(target),
        frame_(frame),
        options_(options),
        sink_(sink),
        start_(Clock::now()),
        newest_answered_(int64_t{options.frames.first} - 1) {}

  absl::StatusOr<StreamEnd> Run();

 private:
  using Stream = grpc::ClientReaderWriter<v1::StreamRequest, v1::FrameResult>;

  // The first channel of target_.channels from `from` on (cyclically) that is ready within 10 s,
  // into channel_; false when none is.
  bool PickChannel(size_t from);
  // One stream, from frame `next` on.
  Pass StreamFrom(int32_t next);
  // The writer thread: frames `next` … last, at the rate; `sent_upto` follows what was written.
  void WriteFrames(Stream* stream, int32_t next, std::atomic<int64_t>* sent_upto);
  // Until the stream ends or a result cannot be taken.
  void ReadResults(Stream* stream, grpc::ClientContext* ctx, Pass* pass);

  const StreamTarget& target_;
  const std::function<v1::SceneFrame(int32_t)>& frame_;
  const StreamReplayOptions& options_;
  StreamSink* const sink_;
  const Clock::time_point start_;

  size_t channel_ = 0;  // the index in target_.channels of the current stream's
  int64_t newest_answered_;
  absl::Status results_status_;
  std::vector<std::string> replicas_;

  // Lockstep: the writer waits for the result of the frame before the one it sends.
  std::mutex step_mu_;
  std::condition_variable step_cv_;
  int64_t answered_upto_ = 0;  // the newest frame with a result on the current stream
  bool reader_done_ = false;
};

bool StreamReplayer::PickChannel(size_t from) {
  const size_t n = target_.channels.size();
  const auto until = std::chrono::system_clock::now() + kReconnectWait;
  do {
    for (size_t i = 0; i < n; ++i) {
      const size_t c = (from + i) % n;
      // A short wait each: a replica that is down fails its connect within it.
      const auto deadline = std::min(until, std::chrono::system_clock::now() + kPickWait);
      if (target_.channels[c]->WaitForConnected(deadline)) {
        channel_ = c;
        return true;
      }
    }
  } while (std::chrono::system_clock::now() < until);
  return false;
}

absl::StatusOr<StreamEnd> StreamReplayer::Run() {
  const int32_t last = options_.frames.last;
  const bool several = target_.channels.size() > 1;
  if (several && !PickChannel(0)) {
    return absl::UnavailableError(
        absl::StrCat("no replica of ", target_.name, " was ready within 10 s"));
  }
  int32_t breaks = 0;
  grpc::Status status;
  for (int32_t next = options_.frames.first;;) {
    if (channel_ < target_.names.size()) replicas_.push_back(target_.names[channel_]);
    const Pass pass = StreamFrom(next);
    status = pass.status;
    // The first stream refused outright: a wrong target or no server, nothing to report.
    if (!pass.configured && breaks == 0) {
      return absl::Status(static_cast<absl::StatusCode>(status.error_code()), Describe(status));
    }
    // The first stream failing before any result is a wrong target or a server down: reported
    // as such, not retried.
    const bool reconnect = status.error_code() == grpc::StatusCode::UNAVAILABLE &&
                           results_status_.ok() && (pass.got_result || breaks > 0) &&
                           breaks < options_.reconnects;
    if (!reconnect) break;
    ++breaks;
    sink_->Break(pass.answered, pass.sent_upto, Describe(status));
    next = static_cast<int32_t>(pass.sent_upto + 1);
    if (next > last) {
      status = grpc::Status::OK;  // every frame was sent: nothing to go on with
      break;
    }
    const bool ready = several ? PickChannel(channel_ + 1)
                               : target_.channels[0]->WaitForConnected(
                                     std::chrono::system_clock::now() + kReconnectWait);
    if (!ready) {
      status = grpc::Status(
          grpc::StatusCode::UNAVAILABLE,
          absl::StrCat("the stream broke (", Describe(pass.status), ") and no replica of ",
                       target_.name, " was ready within 10 s"));
      break;
    }
  }
  return StreamEnd{status, results_status_, newest_answered_, replicas_};
}

Pass StreamReplayer::StreamFrom(int32_t next) {
  grpc::ClientContext ctx;
  target_.prepare(&ctx);
  ctx.set_deadline(std::chrono::system_clock::time_point::max());  // as long as the file lasts
  const std::unique_ptr<v1::SceneStream::Stub> stub =
      v1::SceneStream::NewStub(target_.channels[channel_]);
  std::unique_ptr<Stream> stream = stub->StreamScene(&ctx);
  v1::StreamRequest config;
  config.mutable_config()->set_model(options_.model);
  config.mutable_config()->set_fallback_model(options_.fallback_model);
  config.mutable_config()->set_packed_results(options_.packed);
  config.mutable_config()->set_packed_incomplete(options_.packed);
  Pass pass;
  pass.sent_upto = int64_t{next} - 1;
  pass.answered = int64_t{next} - 1;
  {
    std::lock_guard<std::mutex> lock(step_mu_);
    answered_upto_ = int64_t{next} - 1;
    reader_done_ = false;
  }
  pass.configured = stream->Write(config);
  if (pass.configured) {
    std::atomic<int64_t> sent_upto{pass.sent_upto};
    std::thread writer([&] { WriteFrames(stream.get(), next, &sent_upto); });
    ReadResults(stream.get(), &ctx, &pass);
    {
      std::lock_guard<std::mutex> lock(step_mu_);
      reader_done_ = true;
      step_cv_.notify_all();
    }
    writer.join();
    pass.sent_upto = sent_upto;
  }
  pass.status = stream->Finish();
  return pass;
}

void StreamReplayer::WriteFrames(Stream* stream, int32_t next, std::atomic<int64_t>* sent_upto) {
  const ReplayRate& rate = options_.rate;
  v1::StreamRequest r;
  for (int32_t f = next; f <= options_.frames.last; ++f) {
    if (rate.lockstep()) {
      {
        std::unique_lock<std::mutex> lock(step_mu_);
        step_cv_.wait(lock, [&] { return answered_upto_ >= f - 1 || reader_done_; });
        if (reader_done_) break;
      }
      const bool turn = sink_->AwaitTurn(f, [&] {
        std::lock_guard<std::mutex> lock(step_mu_);
        return reader_done_;
      });
      if (!turn) break;
    } else if (rate.speedup() > 0) {
      std::this_thread::sleep_until(
          start_ + std::chrono::microseconds(static_cast<int64_t>((f - options_.frames.first) *
                                                                  kNgsimFrameUs / rate.speedup())));
    }
    *r.mutable_frame() = frame_(f);
    sink_->Sent(f);
    if (!stream->Write(r)) break;
    *sent_upto = f;
  }
  stream->WritesDone();
}

void StreamReplayer::ReadResults(Stream* stream, grpc::ClientContext* ctx, Pass* pass) {
  v1::FrameResult r;
  while (stream->Read(&r)) {
    const AnswerBytes bytes = AnswerBytesOf(r);
    // The packed form as messages: everything below reads `predictions` and `incomplete`.
    if (absl::Status s = api::UnpackFrameResult(&r); !s.ok()) {
      results_status_ =
          absl::DataLossError(absl::StrCat("frame ", r.frame_id(), ": ", s.message()));
      ctx->TryCancel();
      break;
    }
    const int64_t frame_id = r.frame_id();
    pass->got_result = true;
    pass->answered = std::max(pass->answered, frame_id);
    newest_answered_ = std::max(newest_answered_, pass->answered);
    if (results_status_.ok()) {
      results_status_ = sink_->Take(std::move(r), bytes);
      // Predictions that cannot be saved are not worth computing.
      if (!results_status_.ok()) ctx->TryCancel();
    }
    r.Clear();
    if (options_.rate.lockstep()) {
      std::lock_guard<std::mutex> lock(step_mu_);
      answered_upto_ = std::max(answered_upto_, frame_id);
      step_cv_.notify_all();
    }
  }
}

// One stream's frames and results straight to the progress, the tally and the file.
class DirectSink final : public StreamSink {
 public:
  DirectSink(ReplayProgress* progress, ReplayTally* tally, PredictionsWriter* out)
      : progress_(progress), tally_(tally), out_(out) {}

  void Sent(int64_t frame_id) override { progress_->Sent(frame_id); }
  absl::Status Take(v1::FrameResult result, const AnswerBytes& wire_bytes) override {
    progress_->Read(result);
    tally_->Add(result, wire_bytes);
    return out_ != nullptr ? out_->Add(result) : absl::OkStatus();
  }
  void Break(int64_t after_frame, int64_t sent_upto, std::string why) override {
    tally_->AddBreak(after_frame, sent_upto - after_frame, std::move(why));
  }

 private:
  ReplayProgress* const progress_;
  ReplayTally* const tally_;
  PredictionsWriter* const out_;
};

}  // namespace

absl::StatusOr<StreamEnd> ReplayStream(const StreamTarget& target, const FrameIndex& frames,
                                       const StreamReplayOptions& options, ReplayProgress* progress,
                                       ReplayTally* tally, PredictionsWriter* out) {
  DirectSink sink(progress, tally, out);
  const std::function<v1::SceneFrame(int32_t)> frame = [&](int32_t f) {
    return NgsimSceneFrame(frames, f, options.packed);
  };
  return ReplayStreamTo(target, frame, options, &sink);
}

absl::StatusOr<StreamEnd> ReplayStreamTo(const StreamTarget& target,
                                         const std::function<v1::SceneFrame(int32_t)>& frame,
                                         const StreamReplayOptions& options, StreamSink* sink) {
  return StreamReplayer(target, frame, options, sink).Run();
}

}  // namespace trajpred::client
