#include "tests/soak/soak_load.h"

#include <algorithm>
#include <chrono>
#include <future>
#include <memory>
#include <random>
#include <utility>

#include "absl/strings/str_cat.h"
#include "client/generated_scenes.h"
#include "grpcpp/grpcpp.h"
#include "trajpred/v1/stream.grpc.pb.h"
#include "trajpred/v1/trajpred.grpc.pb.h"

namespace trajpred::soak {
namespace {

namespace v1 = trajpred::v1;
using Clock = std::chrono::steady_clock;

// Each channel its own HTTP/2 connection (gRPC would otherwise share one subchannel between
// channels to the same target), so that a new client is a new connection for the server.
std::shared_ptr<grpc::Channel> NewChannel(const std::string& target) {
  grpc::ChannelArguments args;
  args.SetInt("grpc.use_local_subchannel_pool", 1);
  return grpc::CreateCustomChannel(target, grpc::InsecureChannelCredentials(), args);
}

void SetDeadline(grpc::ClientContext* ctx, absl::Duration timeout) {
  ctx->set_deadline(std::chrono::system_clock::now() + absl::ToChronoNanoseconds(timeout));
}

}  // namespace

Load::Load(LoadOptions options, Tally* tally) : options_(std::move(options)), tally_(tally) {}

Load::~Load() {
  Drain();
  Join();
}

void Load::Start() {
  for (int i = 0; i < options_.predict_callers; ++i) {
    threads_.emplace_back([this, i] { PredictCaller(i); });
  }
  for (int i = 0; i < options_.batch_callers; ++i) {
    threads_.emplace_back([this, i] { BatchCaller(i); });
  }
  for (int i = 0; i < options_.streams; ++i) threads_.emplace_back([this, i] { Streamer(i); });
  churner_ = std::thread([this] { Churner(); });
}

void Load::StopChurn() {
  churn_stopped_ = true;
  if (churner_.joinable()) churner_.join();
}

void Load::Drain() { draining_ = true; }

void Load::Join() {
  StopChurn();
  for (std::thread& t : threads_) t.join();
  threads_.clear();
}

CallContext Load::Context(bool cancelled_by_us) const {
  return CallContext{draining_.load(), cancelled_by_us};
}

void Load::CheckVersion(const char* kind, const std::string& version) {
  if (options_.versions.count(version) == 0) {
    tally_->Fail(kind, absl::StrCat("answered by weights version '", version,
                                    "', which is none of the valid files the soak wrote"));
  }
}

bool Load::SleepUntil(Clock::time_point until) const {
  while (!draining_) {
    const Clock::time_point now = Clock::now();
    if (now >= until) return true;
    std::this_thread::sleep_for(
        std::min<Clock::duration>(until - now, std::chrono::milliseconds(50)));
  }
  return false;
}

void Load::PredictCaller(int index) {
  auto stub = v1::TrajectoryPredictor::NewStub(NewChannel(options_.target));
  std::mt19937_64 rng(1000 + index);
  std::vector<v1::PredictRequest> requests(16);
  for (v1::PredictRequest& r : requests) *r.mutable_scene() = client::GenerateScene(rng);
  for (size_t i = 0; !draining_; ++i) {
    grpc::ClientContext ctx;
    SetDeadline(&ctx, options_.call_timeout);
    v1::PredictResponse response;
    const grpc::Status s = stub->Predict(&ctx, requests[i % requests.size()], &response);
    tally_->Record("Predict", s.error_code(), Context(), s.error_message());
    if (s.ok()) CheckVersion("Predict", response.model().version());
  }
}

void Load::BatchCaller(int index) {
  auto stub = v1::TrajectoryPredictor::NewStub(NewChannel(options_.target));
  std::mt19937_64 rng(2000 + index);
  std::vector<v1::BatchPredictRequest> requests(4);
  for (v1::BatchPredictRequest& r : requests) {
    for (int k = 0; k < options_.batch_scenes; ++k) *r.add_scenes() = client::GenerateScene(rng);
  }
  for (size_t i = 0; !draining_; ++i) {
    grpc::ClientContext ctx;
    SetDeadline(&ctx, options_.call_timeout);
    v1::BatchPredictResponse response;
    const grpc::Status s = stub->BatchPredict(&ctx, requests[i % requests.size()], &response);
    tally_->Record("BatchPredict", s.error_code(), Context(), s.error_message());
    if (!s.ok()) continue;
    CheckVersion("BatchPredict", response.model().version());
    if (response.results_size() != options_.batch_scenes) {
      tally_->Fail("BatchPredict", absl::StrCat(response.results_size(), " results for ",
                                                options_.batch_scenes, " scenes"));
    }
    for (const v1::SceneResult& r : response.results()) {
      const auto code =
          static_cast<grpc::StatusCode>(r.has_error() ? r.error().code() : grpc::StatusCode::OK);
      tally_->Record("BatchPredict scene", code, Context(), r.error().message());
    }
  }
}

void Load::Streamer(int index) {
  // Staggered, so the streams' passes do not start and end together.
  if (!SleepUntil(Clock::now() + std::chrono::milliseconds(700) * index)) return;
  // One connection per stream for all its passes; new connections are the churn's part.
  const std::shared_ptr<grpc::Channel> channel = NewChannel(options_.target);
  while (!draining_) StreamPass(index, channel);
}

void Load::StreamPass(int index, const std::shared_ptr<grpc::Channel>& channel) {
  auto stub = v1::SceneStream::NewStub(channel);
  const std::vector<v1::SceneFrame>& frames = options_.frames->frames;
  const auto period = std::chrono::duration_cast<Clock::duration>(
      std::chrono::duration<double>(1.0 / options_.stream_fps));
  grpc::ClientContext ctx;
  // Generous: the pass itself takes frames / fps; a stream that runs far beyond it is stuck.
  SetDeadline(&ctx, absl::Seconds(3.0 * static_cast<double>(frames.size()) / options_.stream_fps) +
                        options_.call_timeout);
  std::unique_ptr<grpc::ClientReaderWriter<v1::StreamRequest, v1::FrameResult>> stream =
      stub->StreamScene(&ctx);
  std::thread reader([&] {
    v1::FrameResult r;
    while (stream->Read(&r)) {
      counters_.frames_skipped += r.skipped_frames();
      if (r.has_error() && r.error().code() != 0) {
        tally_->Record("StreamScene frame", static_cast<grpc::StatusCode>(r.error().code()),
                       Context(), r.error().message());
        continue;
      }
      tally_->Record("StreamScene frame", grpc::StatusCode::OK, Context());
      counters_.frames_answered++;
      for (const v1::VehiclePrediction& p : r.predictions()) {
        if (p.fallback()) continue;
        CheckVersion("StreamScene frame", r.model().version());
        break;
      }
    }
  });
  v1::StreamRequest config;
  // The built-in fallback answers the vehicles whose neighbourhood is incomplete, so the
  // fallback path runs too.
  config.mutable_config()->set_fallback_model("constant_velocity");
  bool open = stream->Write(config);
  Clock::time_point next = Clock::now();
  for (size_t i = 0; open && i < frames.size() && SleepUntil(next); ++i, next += period) {
    v1::StreamRequest request;
    *request.mutable_frame() = frames[i];
    open = stream->Write(request);
    if (open) counters_.frames_sent++;
  }
  stream->WritesDone();
  reader.join();
  const grpc::Status s = stream->Finish();
  tally_->Record("StreamScene", s.error_code(), Context(),
                 absl::StrCat("stream ", index, ": ", s.error_message()));
  counters_.stream_passes++;
}

void Load::Churner() {
  Clock::time_point next = Clock::now();
  for (int64_t n = 0; !churn_stopped_ && SleepUntil(next); ++n) {
    next += absl::ToChronoNanoseconds(options_.churn_interval);
    ChurnClient(n);
    counters_.churn_clients++;
  }
}

void Load::ChurnClient(int64_t n) {
  std::shared_ptr<grpc::Channel> channel = NewChannel(options_.target);
  auto stub = v1::TrajectoryPredictor::NewStub(channel);
  std::mt19937_64 rng(static_cast<uint64_t>(n));
  auto unary = [&](const char* kind, auto call) {
    grpc::ClientContext ctx;
    SetDeadline(&ctx, options_.call_timeout);
    const grpc::Status s = call(&ctx);
    tally_->Record(kind, s.error_code(), Context(), s.error_message());
  };
  switch (n % 3) {
    case 0: {  // a few calls of every kind, then gone
      unary("churn GetModelInfo", [&](grpc::ClientContext* ctx) {
        v1::GetModelInfoResponse response;
        return stub->GetModelInfo(ctx, v1::GetModelInfoRequest(), &response);
      });
      unary("churn ListModels", [&](grpc::ClientContext* ctx) {
        v1::ListModelsResponse response;
        return stub->ListModels(ctx, v1::ListModelsRequest(), &response);
      });
      v1::PredictRequest request;
      *request.mutable_scene() = client::GenerateScene(rng);
      unary("churn Predict", [&](grpc::ClientContext* ctx) {
        v1::PredictResponse response;
        return stub->Predict(ctx, request, &response);
      });
      break;
    }
    case 1: {  // a large batch cancelled while the server computes it
      v1::BatchPredictRequest request;
      for (int k = 0; k < 256; ++k) *request.add_scenes() = client::GenerateScene(rng);
      unary("churn GetModelInfo", [&](grpc::ClientContext* ctx) {  // connects first
        v1::GetModelInfoResponse response;
        return stub->GetModelInfo(ctx, v1::GetModelInfoRequest(), &response);
      });
      grpc::ClientContext ctx;
      SetDeadline(&ctx, options_.call_timeout);
      v1::BatchPredictResponse response;
      std::promise<grpc::Status> done;
      stub->async()->BatchPredict(&ctx, &request, &response,
                                  [&done](grpc::Status s) { done.set_value(std::move(s)); });
      std::this_thread::sleep_for(std::chrono::microseconds(rng() % 3000));
      ctx.TryCancel();
      const grpc::Status s = done.get_future().get();
      tally_->Record("churn cancelled BatchPredict", s.error_code(), Context(true),
                     s.error_message());
      break;
    }
    default: {  // a stream that sends a burst of frames and disconnects mid-stream
      auto stream_stub = v1::SceneStream::NewStub(channel);
      grpc::ClientContext ctx;
      SetDeadline(&ctx, options_.call_timeout);
      auto stream = stream_stub->StreamScene(&ctx);
      const std::vector<v1::SceneFrame>& frames = options_.frames->frames;
      const size_t first = static_cast<size_t>(rng() % frames.size());
      bool open = true;
      for (size_t i = first; open && i < std::min(frames.size(), first + 40); ++i) {
        v1::StreamRequest request;
        *request.mutable_frame() = frames[i];
        open = stream->Write(request);
      }
      v1::FrameResult result;
      if (open) stream->Read(&result);
      ctx.TryCancel();
      const grpc::Status s = stream->Finish();
      tally_->Record("churn abandoned StreamScene", s.error_code(), Context(true),
                     s.error_message());
      break;
    }
  }
}

}  // namespace trajpred::soak
