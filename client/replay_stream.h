// Streams a recording's frames to SceneStream as a traffic-management centre would, and reads
// the results as they come. A writer thread sends the frames at the replay's rate (a schedule
// from the start, as fast as the stream takes them, or each once the previous result is read)
// while the calling thread reads the results, unpacks them and hands each to the progress, the
// tally and the predictions file. A stream that ends UNAVAILABLE after a result (its replica
// stopped or the connection broke) is reopened, up to `reconnects` times, on whichever replica
// the target picks, going on from the first frame it did not send; the tally counts each break.
// ReplayStreamTo is that one stream's replay with its frames and results going anywhere (the
// sections of client/replay_sections.h each run one).
#ifndef TRAJPRED_CLIENT_REPLAY_STREAM_H_
#define TRAJPRED_CLIENT_REPLAY_STREAM_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "client/replay_input.h"
#include "client/replay_options.h"
#include "client/replay_predictions.h"
#include "client/replay_progress.h"
#include "client/replay_tally.h"
#include "grpcpp/grpcpp.h"
#include "model/dataset/pieces.h"

namespace trajpred::client {

struct StreamReplayOptions {
  FrameRange frames;
  ReplayRate rate;
  bool packed = false;  // frames sent packed, results asked packed
  std::string model;
  std::string fallback_model;
  int32_t reconnects = 5;
};

// Where the streams go: the channels, what every call carries (Connection::Prepare: the token;
// the deadline it sets is lifted, as a stream lasts as long as the file) and the target's name
// for messages. One channel is used as it is (a balancing one picks the replica of each stream;
// a refused first stream is the replay's error). Several are replicas in order of preference: a
// stream goes to the first one that is ready within 10 s, and after a break the ones after the
// lost replica's are tried first.
struct StreamTarget {
  std::vector<std::shared_ptr<grpc::Channel>> channels;
  std::vector<std::string> names;  // of each channel, for the report; may be empty
  std::function<void(grpc::ClientContext*)> prepare;
  std::string name;
};

// How the replay ended.
struct StreamEnd {
  // The last stream's status: OK when every frame was answered (or every frame was sent before
  // a break), UNAVAILABLE when the streams broke more often than allowed or no replica was ready
  // within 10 s of a break, the stream's own error otherwise.
  grpc::Status status;
  // OK unless an answer could not be unpacked (DataLoss naming the frame) or the predictions
  // file refused it; the replay stopped there.
  absl::Status results_status;
  // The newest frame answered over every stream; frames.first − 1 when none.
  int64_t newest_answered = 0;
  // The names (StreamTarget::names) of the channels each stream went to, in order; empty
  // without names.
  std::vector<std::string> replicas;
};

// Where one stream's frames are announced and its results go. Sent is called on the writer
// thread, Take and Break on the reading one (the caller's).
class StreamSink {
 public:
  virtual ~StreamSink() = default;
  // Frame `frame_id` is being written.
  virtual void Sent(int64_t frame_id) = 0;
  // A result, unpacked, and its size on the wire before. Not OK stops the replay (the stream is
  // cancelled) with that status as StreamEnd::results_status.
  virtual absl::Status Take(trajpred::v1::FrameResult result, const AnswerBytes& wire_bytes) = 0;
  // The stream ended after the result of `after_frame` with frames after_frame + 1 … sent_upto
  // sent and never to be answered, because of `why`; a new stream goes on after sent_upto.
  virtual void Break(int64_t after_frame, int64_t sent_upto, std::string why) = 0;
  // In lockstep, once the stream's own result of the frame before is read: blocks until frame
  // `frame_id` may be written (sections wait for every section's result of the frame before);
  // false, at once or later, when `abandoned()` (the stream ended) and it is not to be.
  virtual bool AwaitTurn(int64_t frame_id, const std::function<bool()>& abandoned) {
    (void)frame_id;
    (void)abandoned;
    return true;
  }
};

// Replays `options.frames` of `frames` to `target`. Sent frames go to `progress`; every result,
// unpacked, to `progress`, `tally` and `out` (none when null). Errors: the first stream refused
// before any result (a wrong target or no server; the message is its status), as nothing was
// replayed.
absl::StatusOr<StreamEnd> ReplayStream(const StreamTarget& target, const FrameIndex& frames,
                                       const StreamReplayOptions& options, ReplayProgress* progress,
                                       ReplayTally* tally, PredictionsWriter* out);

// The same stream with frame f as `frame(f)` makes it and everything it reads handed to `sink`.
absl::StatusOr<StreamEnd> ReplayStreamTo(
    const StreamTarget& target, const std::function<trajpred::v1::SceneFrame(int32_t)>& frame,
    const StreamReplayOptions& options, StreamSink* sink);

}  // namespace trajpred::client

#endif  // TRAJPRED_CLIENT_REPLAY_STREAM_H_
