// Streams a recording's frames to SceneStream as a traffic-management centre would, and reads
// the results as they come. A writer thread sends the frames at the replay's rate (a schedule
// from the start, as fast as the stream takes them, or each once the previous result is read)
// while the calling thread reads the results, unpacks them and hands each to the progress, the
// tally and the predictions file. A stream that ends UNAVAILABLE after a result (its replica
// stopped or the connection broke) is reopened, up to `reconnects` times, on whichever replica
// the channel picks, going on from the first frame it did not send; the tally counts each break.
#ifndef TRAJPRED_CLIENT_REPLAY_STREAM_H_
#define TRAJPRED_CLIENT_REPLAY_STREAM_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <string>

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

// Where the streams go: the channel, what every call carries (Connection::Prepare: the token;
// the deadline it sets is lifted, as a stream lasts as long as the file) and the target's name
// for messages.
struct StreamTarget {
  std::shared_ptr<grpc::Channel> channel;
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
};

// Replays `options.frames` of `frames` to `target`. Sent frames go to `progress`; every result,
// unpacked, to `progress`, `tally` and `out` (none when null). Errors: the first stream refused
// before any result (a wrong target or no server; the message is its status), as nothing was
// replayed.
absl::StatusOr<StreamEnd> ReplayStream(const StreamTarget& target, const FrameIndex& frames,
                                       const StreamReplayOptions& options, ReplayProgress* progress,
                                       ReplayTally* tally, PredictionsWriter* out);

}  // namespace trajpred::client

#endif  // TRAJPRED_CLIENT_REPLAY_STREAM_H_
