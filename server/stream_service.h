// The gRPC service trajpred.v1.SceneStream (proto/trajpred/v1/stream.proto), callback API.
//
// One reactor per stream keeps a StreamTracks. Every frame read is checked and ingested on the
// network thread; prediction runs on the server's InferenceQueue, one frame at a time per stream,
// with the registry's current weights taken when the frame's prediction starts (so a hot reload
// applies between frames). While a frame is being predicted or its result has not been written
// (the client is not reading), newer frames only feed the tracks: the newest is predicted next
// and the rest are reported as skipped. So a stream holds at most one batch in flight, one result
// waiting to be written and a few frame errors, whatever the client does.
#ifndef TRAJPRED_SERVER_STREAM_SERVICE_H_
#define TRAJPRED_SERVER_STREAM_SERVICE_H_

#include <atomic>
#include <memory>
#include <string>

#include "grpcpp/grpcpp.h"
#include "server/inference_queue.h"
#include "server/metrics.h"
#include "server/model_registry.h"
#include "server/stream_tracks.h"
#include "trajpred/v1/stream.grpc.pb.h"

namespace trajpred::server {

class StreamService final : public trajpred::v1::SceneStream::CallbackService {
 public:
  struct Options {
    int max_streams = 16;  // more concurrent streams are RESOURCE_EXHAUSTED
    StreamTracksOptions tracks;
    std::string bearer_token;  // non-empty: "authorization: Bearer <token>" required
  };

  // metrics counts the streams and their frames (see Metrics); it must outlive the service.
  StreamService(ModelRegistry* registry, InferenceQueue* queue, Metrics* metrics, Options options);

  grpc::ServerBidiReactor<trajpred::v1::StreamRequest, trajpred::v1::FrameResult>* StreamScene(
      grpc::CallbackServerContext* ctx) override;

 private:
  class Reactor;
  // The built-in constant_velocity fallback, for registries that do not serve one.
  std::shared_ptr<const ServedModel> builtin_constant_velocity_;
  ModelRegistry* const registry_;
  InferenceQueue* const queue_;
  Metrics* const metrics_;
  const Options options_;
  std::atomic<int> active_{0};
};

}  // namespace trajpred::server

#endif  // TRAJPRED_SERVER_STREAM_SERVICE_H_
