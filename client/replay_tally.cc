#include "client/replay_tally.h"

#include <utility>

#include "absl/strings/str_cat.h"
#include "google/protobuf/io/coded_stream.h"

namespace trajpred::client {
namespace {

namespace v1 = trajpred::v1;

// The 20 values HorizonRmse takes, from a streamed prediction (empty unless it has 10 points).
std::vector<double> FuturePoints(const v1::VehiclePrediction& p) {
  std::vector<double> xy;
  if (p.future().points_size() != 10) return xy;
  xy.reserve(20);
  for (const v1::Point& point : p.future().points()) {
    xy.push_back(point.x());
    xy.push_back(point.y());
  }
  return xy;
}

}  // namespace

AnswerBytes& AnswerBytes::operator+=(const AnswerBytes& other) {
  total += other.total;
  predictions += other.predictions;
  incomplete += other.incomplete;
  return *this;
}

AnswerBytes AnswerBytesOf(const v1::FrameResult& result) {
  auto field = [](size_t size) {  // every field here has a one-byte tag (numbers below 16)
    return static_cast<int64_t>(1 + google::protobuf::io::CodedOutputStream::VarintSize64(size) +
                                size);
  };
  AnswerBytes b;
  b.total = static_cast<int64_t>(result.ByteSizeLong());  // also caches every part's size
  for (const v1::VehiclePrediction& p : result.predictions()) {
    b.predictions += field(p.GetCachedSize());
  }
  for (const v1::IncompleteVehicle& v : result.incomplete())
    b.incomplete += field(v.GetCachedSize());
  if (result.has_packed_predictions()) {
    b.predictions += field(result.packed_predictions().GetCachedSize());
  }
  if (result.has_packed_incomplete()) {
    b.incomplete += field(result.packed_incomplete().GetCachedSize());
  }
  return b;
}

void ReplayTally::Add(const v1::FrameResult& result, const AnswerBytes& wire_bytes) {
  answer_bytes_ += wire_bytes;
  ++results_;
  skipped_ += result.skipped_frames();
  if (result.has_error()) {
    ++errors_;
    if (first_error_.empty()) first_error_ = result.error().message();
    return;
  }
  FrameCounts counts;
  counts.frame_id = result.frame_id();
  for (const v1::VehiclePrediction& p : result.predictions()) {
    if (p.fallback()) {
      ++counts.fallback;
      fallback_rmse_.Add(recording_, p.vehicle_id(), result.frame_id(), FuturePoints(p));
    } else {
      ++counts.model;
      model_rmse_.Add(recording_, p.vehicle_id(), result.frame_id(), FuturePoints(p));
    }
  }
  counts.incomplete = result.incomplete_size();
  if (counts.model > 0 && !breaks_.empty() && breaks_.back().resumed_at < 0) {
    breaks_.back().resumed_at = result.frame_id();
  }
  ++models_[absl::StrCat(result.model().name(), " ", result.model().architecture(), " ",
                         result.model().version().substr(0, 12))];
  fallback_ += counts.fallback;
  frames_.push_back(counts);
}

void ReplayTally::AddBreak(int64_t after_frame, int64_t lost, std::string why) {
  breaks_.push_back(StreamBreak{after_frame, lost, std::move(why), -1});
}

}  // namespace trajpred::client
