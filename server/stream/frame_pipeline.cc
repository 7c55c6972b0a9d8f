#include "server/stream/frame_pipeline.h"

#include <algorithm>
#include <atomic>
#include <exception>
#include <mutex>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "model/core/scene_layout.h"
#include "server/event_log.h"
#include "server/rpc_common.h"

namespace trajpred::server {

// A frame in the pipeline, shared by its jobs (its chunks and the fallback's).
struct FramePipeline::Call {
  explicit Call(StreamFrame f) : frame(std::move(f)) {}
  StreamFrame frame;  // its snapshot is released once the batch is built
  StreamBatch batch;
  std::vector<float> futures;
  std::vector<float> fallback_futures;
  std::atomic<int> pending{0};  // jobs not done yet, submitted or not
  std::mutex mu;
  absl::Status error;  // the first failed model job's
  absl::Status fallback_error;
};

FramePipeline::FramePipeline(InferenceQueue* queue, Metrics* metrics, int chunk_scenes,
                             int64_t max_result_bytes)
    : queue_(queue),
      metrics_(metrics),
      chunk_scenes_(std::max(1, chunk_scenes)),
      max_result_bytes_(max_result_bytes),
      gate_(std::max(1, queue->options().workers)),
      workers_(std::max(1, queue->options().workers)) {}

FramePipeline::~FramePipeline() = default;

void FramePipeline::Predict(StreamFrame frame) {
  auto call = std::make_shared<Call>(std::move(frame));
  if (!workers_.Run([this, call] { Build(call); })) {
    call->error = absl::UnavailableError(kStreamDrainMessage);
    Finish(call);
  }
}

// On a StreamWorkers thread: the neighbour search and the scenes, then the jobs.
void FramePipeline::Build(const std::shared_ptr<Call>& call) {
  try {
    call->batch = BuildStreamBatch(call->frame.snapshot, SlotUseOf(call->frame.model->model));
  } catch (const std::exception& e) {
    call->error = absl::InternalError(absl::StrCat("the server failed on this frame: ", e.what()));
    Finish(call);
    return;
  }
  call->frame.snapshot = StreamSnapshot();
  const int n = static_cast<int>(call->batch.scene_of.size());
  call->futures.resize(static_cast<size_t>(n) * kFutureFloats);
  const int chunks = (n + chunk_scenes_ - 1) / chunk_scenes_;
  if (call->batch.ego_scene_of.empty()) call->frame.fallback.reset();
  const bool has_fallback = call->frame.fallback != nullptr;
  call->pending.store(chunks + (has_fallback ? 1 : 0));
  if (call->pending.load() == 0) {
    Finish(call);
    return;
  }
  for (int k = 0; k < chunks; ++k) {
    gate_.Enter([this, call, k] {
      const size_t first = static_cast<size_t>(k) * chunk_scenes_;
      const int size =
          static_cast<int>(std::min<size_t>(chunk_scenes_, call->batch.scene_of.size() - first));
      Submit(call, /*is_fallback=*/false, call->batch.scenes.data() + first * kSceneFloats,
             call->batch.masks.data() + first, call->futures.data() + first * kFutureFloats, size);
    });
  }
  // The fallback's job (one per frame, ego-only scenes) goes to the queue without a slot.
  if (has_fallback) {
    const int m = static_cast<int>(call->batch.ego_scene_of.size());
    call->fallback_futures.resize(static_cast<size_t>(m) * kFutureFloats);
    Submit(call, /*is_fallback=*/true, call->batch.ego_scenes.data(), /*masks=*/nullptr,
           call->fallback_futures.data(), m);
  }
}

void FramePipeline::Submit(const std::shared_ptr<Call>& call, bool is_fallback, const float* scenes,
                           const SlotMask* masks, float* futures, int n) {
  InferenceJob job;
  job.model = is_fallback ? call->frame.fallback : call->frame.model;
  job.scenes = scenes;
  job.masks = masks;
  job.futures = futures;
  job.n = n;
  job.cancelled = call->frame.cancelled;
  job.done = [this, call, is_fallback](const absl::Status& s, const JobTiming&) {
    JobDone(call, is_fallback, s);
  };
  if (absl::Status s = queue_->Submit(std::move(job)); !s.ok()) JobDone(call, is_fallback, s);
}

void FramePipeline::JobDone(const std::shared_ptr<Call>& call, bool is_fallback,
                            const absl::Status& s) {
  if (!s.ok()) {
    std::lock_guard<std::mutex> lock(call->mu);
    absl::Status& slot = is_fallback ? call->fallback_error : call->error;
    if (slot.ok()) slot = s;
  }
  if (!is_fallback) gate_.Release();
  if (call->pending.fetch_sub(1) == 1) Finish(call);
}

// Every job of the frame is done (or none was needed): the result is built and handed on.
void FramePipeline::Finish(const std::shared_ptr<Call>& call) {
  trajpred::v1::FrameResult& r = call->frame.result;
  api::RangeCounts outside;
  {
    std::lock_guard<std::mutex> lock(call->mu);
    try {
      if (!call->error.ok()) {
        api::SetFrameError(
            absl::Status(call->error.code(),
                         absl::StrCat("frame ", r.frame_id(), ": ", call->error.message())),
            &r);
      } else {
        const trajpred::v1::ModelRef model = r.model();
        trajpred::v1::ModelRef fallback_model;
        api::FrameAnswers answers{&call->batch, call->futures, &model, {}, nullptr};
        answers.range = RangeOf(*call->frame.model);
        if (call->frame.fallback != nullptr && call->fallback_error.ok()) {
          FillModelRef(*call->frame.fallback, &fallback_model);
          answers.fallback_futures = call->fallback_futures;
          answers.fallback_model = &fallback_model;
          answers.fallback_range = RangeOf(*call->frame.fallback);
        }
        outside = api::AddFrameAnswers(answers, call->frame.form, &r);
      }
    } catch (const std::exception& e) {
      const int64_t frame_id = r.frame_id();
      r.Clear();
      r.set_frame_id(frame_id);
      api::SetFrameError(
          absl::InternalError(absl::StrCat("frame ", frame_id, ": the server failed: ", e.what())),
          &r);
    }
    if (!r.has_error()) {
      const size_t bytes = r.ByteSizeLong();
      if (bytes > static_cast<uint64_t>(max_result_bytes_)) {
        const int vehicles = static_cast<int>(call->batch.vehicles.size());
        api::ClearFrameAnswers(&r);
        api::SetFrameError(
            absl::ResourceExhaustedError(absl::StrCat(
                "frame ", r.frame_id(), ": its answer for ", vehicles, " vehicles takes ", bytes,
                " bytes, more than this server's message limit of ", max_result_bytes_,
                " (--max_message_bytes); ask for packed_results and packed_incomplete, or send "
                "fewer vehicles per frame (the frame's tracks are kept)")),
            &r);
        metrics_->RecordStreamResultTooLarge();
        LogEvent("stream_result_too_large",
                 {{"frame", absl::StrCat(r.frame_id())},
                  {"vehicles", absl::StrCat(vehicles)},
                  {"bytes", absl::StrCat(bytes)},
                  {"max_message_bytes", absl::StrCat(max_result_bytes_)},
                  {"packed_results", call->frame.form.packed_predictions ? "true" : "false"},
                  {"packed_incomplete", call->frame.form.packed_incomplete ? "true" : "false"}});
      }
    }
    if (r.has_error()) {
      metrics_->RecordStreamFrameRefused();
    } else {
      metrics_->RecordOutsideTrainedRange(call->frame.model->name, outside.model);
      if (outside.fallback > 0) {
        metrics_->RecordOutsideTrainedRange(call->frame.fallback->name, outside.fallback);
      }
      metrics_->RecordStreamFramePredicted(static_cast<int>(call->batch.vehicles.size()),
                                           absl::Now() - call->frame.arrived);
    }
  }
  call->frame.done(std::move(r));
}

}  // namespace trajpred::server
