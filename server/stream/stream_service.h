// The gRPC service trajpred.v1.SceneStream (proto/trajpred/v1/stream.proto), callback API: the
// open streams (one StreamReactor each, at most `max_streams`) and the drain.
//
// Every frame read is decoded (stream_codec.h), checked and ingested into its stream's tracks on
// the network thread (O(n) in its vehicles); the newest frame's histories are copied out there
// too, and the service's FramePipeline does the rest off the gRPC threads: the neighbour search
// and scenes on the StreamWorkers, the jobs of `chunk_scenes` through the ChunkGate to the
// server's InferenceQueue (at most one per inference worker at a time over all streams, so a
// large frame uses every core while other calls' jobs still get in between), the result
// reassembled in order. One frame computes at a time per stream, on the registry's current
// weights taken when it starts (a hot reload applies between frames). While a frame is being
// predicted or its result has not been written (the client is not reading), newer frames only
// feed the tracks: the newest is predicted next and the rest are reported as skipped. So a
// stream holds at most one frame in flight, one result waiting to be written and a few frame
// errors, whatever the client does.
#ifndef TRAJPRED_SERVER_STREAM_STREAM_SERVICE_H_
#define TRAJPRED_SERVER_STREAM_STREAM_SERVICE_H_

#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <string>
#include <thread>
#include <unordered_set>

#include "absl/time/time.h"
#include "grpcpp/grpcpp.h"
#include "server/inference_queue.h"
#include "server/metrics.h"
#include "server/model_registry.h"
#include "server/stream/frame_pipeline.h"
#include "server/stream/stream_reactor.h"
#include "server/stream/stream_tracks.h"
#include "server/token_check.h"
#include "trajpred/v1/stream.grpc.pb.h"

namespace trajpred::server {

class StreamService final : public trajpred::v1::SceneStream::CallbackService {
 public:
  struct Options {
    int max_streams = 16;  // more concurrent streams are RESOURCE_EXHAUSTED
    StreamTracksOptions tracks;
    const TokenCheck* token = nullptr;  // non-null: its tokens are required
    // Scenes per inference job of a frame, ≥ 1; a multiple of 64 (the layer path's chunk; the
    // packed kernels' is 32) keeps the answers bit-identical to one job per frame.
    int chunk_scenes = 128;
    // Largest FrameResult sent, the server's --max_message_bytes: a larger one becomes a frame
    // error (frame_pipeline.h) rather than ending its stream.
    int64_t max_result_bytes = 16 << 20;
  };

  // What the drain did, for its log line.
  struct DrainCounts {
    int open_at_start = 0;  // streams open when Drain was called
    int64_t refused = 0;    // streams opened during the drain (refused UNAVAILABLE)
    int64_t ended = 0;      // streams that ended during the drain
  };

  // metrics counts the streams and their frames (see Metrics); it must outlive the service, as
  // must the queue (whose workers also size the pipeline's threads and gate).
  StreamService(ModelRegistry* registry, InferenceQueue* queue, Metrics* metrics, Options options);
  ~StreamService();  // the streams must be over (the gRPC server shut down)

  grpc::ServerBidiReactor<trajpred::v1::StreamRequest, trajpred::v1::FrameResult>* StreamScene(
      grpc::CallbackServerContext* ctx) override;

  // The drain: new streams are refused UNAVAILABLE; every open one stops taking frames, answers
  // the frame it is computing and ends UNAVAILABLE with kStreamDrainMessage (frame_pipeline.h).
  // A stream still open shortly before `deadline` (its client does not read, or its frame
  // outlasts the grace period) is ended so then, whatever is in flight, ahead of gRPC cancelling
  // the calls. Returns at once; later calls do nothing.
  void Drain(absl::Time deadline);

  int open_streams() const;
  DrainCounts drain_counts() const;

 private:
  // Admits a new stream into reactors_, or says why not.
  grpc::Status Admit(StreamReactor* reactor);
  void Remove(StreamReactor* reactor);
  void EndStragglersAt(absl::Time when);

  const Options options_;
  StreamContext context_;  // set in the constructor, then read-only

  // std::mutex rather than absl::Mutex: Debian's Abseil is not built for TSan.
  mutable std::mutex mu_;  // taken before any reactor's own lock, never after
  std::condition_variable changed_;
  std::unordered_set<StreamReactor*> reactors_;  // the open streams, guarded by mu_
  bool draining_ = false;                        // guarded by mu_
  bool stopping_ = false;                        // guarded by mu_
  DrainCounts drain_;                            // guarded by mu_
  std::thread straggler_thread_;                 // started by Drain
  FramePipeline pipeline_;                       // last: its frames are done before the rest goes
};

}  // namespace trajpred::server

#endif  // TRAJPRED_SERVER_STREAM_STREAM_SERVICE_H_
