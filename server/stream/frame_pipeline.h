// A streamed frame's way from the tracks' snapshot to its FrameResult, off the gRPC threads.
//
// A StreamWorkers thread builds the frame's batch (BuildStreamBatch: the neighbour search and
// the scenes with the slots the frame's model reads, by its SlotUse); its scenes and slot masks
// go to the InferenceQueue in jobs of `chunk_scenes`, each through the ChunkGate, and the
// ego-only scenes of the vehicles the model does not answer in one job to the fallback model. When
// the last job is done, the answers become the result (AddFrameAnswers, in the stream's form), the
// frame is counted in the Metrics as predicted or refused, and the result goes to the frame's
// `done`. A failed model job makes the frame a refused one; a failed fallback job only leaves the
// incomplete vehicles unanswered. A result larger than `max_result_bytes` (the server's message
// limit, which gRPC would end the whole stream over) loses its answers for an error naming the
// limits, is counted as refused and too large, and logged. Thread-safe.
#ifndef TRAJPRED_SERVER_STREAM_FRAME_PIPELINE_H_
#define TRAJPRED_SERVER_STREAM_FRAME_PIPELINE_H_

#include <cstdint>
#include <functional>
#include <memory>

#include "absl/time/time.h"
#include "proto/codec/stream_codec.h"
#include "server/inference_queue.h"
#include "server/metrics.h"
#include "server/model_registry.h"
#include "server/stream/chunk_gate.h"
#include "server/stream/stream_tracks.h"
#include "server/stream/stream_workers.h"
#include "trajpred/v1/stream.pb.h"

namespace trajpred::server {

// The message of the UNAVAILABLE a stream gets when the server drains (also the error of a frame
// handed to a pipeline that has stopped).
inline constexpr char kStreamDrainMessage[] =
    "the server is shutting down; reconnect (a new stream needs 3 s of frames before its first "
    "predictions)";

// One frame to predict, with the weights it runs on (taken when it starts) and where its result
// goes.
struct StreamFrame {
  StreamSnapshot snapshot;
  std::shared_ptr<const ServedModel> model;
  std::shared_ptr<const ServedModel> fallback;  // null: incomplete vehicles are only listed
  api::ResultForm form;
  // The result so far: frame id and time, skipped frames, tracked vehicles and model.
  trajpred::v1::FrameResult result;
  absl::Time arrived;  // when the frame was read, for the latency metric
  // True once nobody waits for the answer: jobs not yet computed are dropped (may be empty).
  std::function<bool()> cancelled;
  // Called exactly once with the finished result, on a worker's thread or inside Predict.
  std::function<void(trajpred::v1::FrameResult)> done;
};

class FramePipeline {
 public:
  // `chunk_scenes` ≥ 1: scenes per inference job; a multiple of 64 (the layer path's chunk; the
  // packed kernels' is 32) keeps the answers bit-identical to one job per frame. The StreamWorkers
  // and the ChunkGate get one thread and one slot per worker of `queue`. `queue` and `metrics` must
  // outlive the pipeline, and so must the frames' callbacks' targets until `done` has run.
  FramePipeline(InferenceQueue* queue, Metrics* metrics, int chunk_scenes,
                int64_t max_result_bytes);
  ~FramePipeline();  // builds the frames handed in, then joins the workers
  FramePipeline(const FramePipeline&) = delete;
  FramePipeline& operator=(const FramePipeline&) = delete;

  // Starts predicting `frame`; returns at once.
  void Predict(StreamFrame frame);

 private:
  struct Call;
  void Build(const std::shared_ptr<Call>& call);
  void Submit(const std::shared_ptr<Call>& call, bool is_fallback, const float* scenes,
              const SlotMask* masks, float* futures, int n);
  void JobDone(const std::shared_ptr<Call>& call, bool is_fallback, const absl::Status& s);
  void Finish(const std::shared_ptr<Call>& call);

  InferenceQueue* const queue_;
  Metrics* const metrics_;
  const int chunk_scenes_;
  const int64_t max_result_bytes_;
  ChunkGate gate_;
  StreamWorkers workers_;  // last: its threads stop first
};

}  // namespace trajpred::server

#endif  // TRAJPRED_SERVER_STREAM_FRAME_PIPELINE_H_
