// One SceneStream call: the state machine between gRPC's callbacks, the stream's tracks and the
// FramePipeline (the StreamService owns the shared parts and the set of open streams).
//
// Every request read is handled on the network thread: a config sets the models and the result
// form; a frame is decoded (stream_codec.h) and ingested, or answered at once with its error. One
// frame computes at a time: the newest ingested frame's snapshot goes to the pipeline when no
// prediction is in flight and no result waits to be written; frames ingested meanwhile are
// reported as skipped in the next result. The stream ends OK after the client's last frame is
// answered, CANCELLED when the client goes, with the first error that ends it (a bad config or
// request, a server failure), or UNAVAILABLE when the server drains. The reactor deletes itself
// once gRPC is done with it and no frame of it is computing.
#ifndef TRAJPRED_SERVER_STREAM_STREAM_REACTOR_H_
#define TRAJPRED_SERVER_STREAM_STREAM_REACTOR_H_

#include <cstdint>
#include <deque>
#include <exception>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "absl/strings/string_view.h"
#include "absl/time/time.h"
#include "grpcpp/grpcpp.h"
#include "proto/codec/stream_codec.h"
#include "server/metrics.h"
#include "server/model_registry.h"
#include "server/stream/frame_pipeline.h"
#include "server/stream/stream_tracks.h"
#include "server/token_check.h"
#include "trajpred/v1/stream.grpc.pb.h"

namespace trajpred::server {

class StreamReactor;

// What the streams of one service share. The service owns it and outlives its streams.
struct StreamContext {
  ModelRegistry* registry = nullptr;
  Metrics* metrics = nullptr;  // counts the streams and their frames
  FramePipeline* pipeline = nullptr;
  StreamTracksOptions tracks;
  const TokenCheck* token = nullptr;  // non-null: its tokens are required
  // Admits a new stream among the open ones, or says why not; `remove` is called once for each
  // stream admitted, just before its final status is sent (not under the service's lock).
  std::function<grpc::Status(StreamReactor*)> admit;
  std::function<void(StreamReactor*)> remove;
};

class StreamReactor final
    : public grpc::ServerBidiReactor<trajpred::v1::StreamRequest, trajpred::v1::FrameResult> {
 public:
  // What to do once the stream's lock is released: gRPC and the pipeline are never called under
  // it.
  struct Actions {
    bool read = false;
    bool write = false;
    bool finish = false;
    grpc::Status status;
    std::optional<StreamFrame> frame;  // to predict
    bool any() const { return read || write || finish || frame.has_value(); }
  };

  // Checks the token, asks to be admitted (finishing at once if either fails) and starts reading.
  StreamReactor(const StreamContext* context, grpc::CallbackServerContext* ctx);

  void OnReadDone(bool ok) override;
  void OnWriteDone(bool ok) override;
  void OnCancel() override;
  void OnDone() override;

  // For the service's drain, under its lock; the actions are then Run without it. Drain: no more
  // frames are taken, and the stream ends UNAVAILABLE with kStreamDrainMessage once the frame in
  // flight is answered. EndNow: the stream ends so at once, whatever is in flight.
  void Drain(Actions* actions);
  void EndNow(Actions* actions);
  void Run(Actions& actions);

 private:
  // Ends the stream with the first status given; `client_text`, a string of the client's that
  // `message` quotes, is shortened there (ToGrpcStatus), as the status goes in a trailer.
  void End(grpc::StatusCode code, absl::string_view message, absl::string_view client_text = {});
  void Fail(const std::exception& e);
  void Skip(int64_t frame_id);
  void Handle();
  void Configure(const trajpred::v1::StreamConfig& config);
  void Advance(Actions* actions);
  bool StartPrediction(Actions* actions);
  void FrameDone(trajpred::v1::FrameResult result);

  const StreamContext* const context_;
  std::mutex mu_;
  StreamTracks tracks_;
  // The read buffer: only touched between StartRead and OnReadDone.
  trajpred::v1::StreamRequest request_;
  trajpred::v1::FrameResult writing_msg_;  // the write buffer, while writing_
  bool configured_ = false;
  std::string model_name_;
  std::string fallback_name_;
  api::ResultForm form_;
  bool have_pending_ = false;  // the newest ingested frame awaits prediction
  int64_t pending_frame_id_ = 0;
  absl::Time pending_arrived_;
  int64_t skipped_ = 0;
  std::vector<int64_t> skipped_ids_;
  std::deque<trajpred::v1::FrameResult> outbox_;
  bool predicting_ = false;
  bool writing_ = false;
  bool reads_done_ = false;
  bool cancelled_ = false;
  bool ending_ = false;
  bool finished_ = false;
  bool started_ = false;  // the constructor is done: the drain may finish the stream
  bool draining_ = false;
  bool done_ = false;  // OnDone has run: the frame's `done` deletes the reactor
  grpc::Status status_;
};

}  // namespace trajpred::server

#endif  // TRAJPRED_SERVER_STREAM_STREAM_REACTOR_H_
