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

// The row of `track` (null: none) at `frame`; null when the track does not hold that frame.
const TrackRow* RowAt(const Recording& recording, const Track* track, int64_t frame) {
  if (track == nullptr || frame < track->first_frame || frame > track->last_frame()) {
    return nullptr;
  }
  return &recording.row(*track, static_cast<int32_t>(frame));
}

}  // namespace

LaneCoverage& LaneCoverage::operator+=(const LaneCoverage& other) {
  vehicles += other.vehicles;
  model += other.model;
  fallback += other.fallback;
  return *this;
}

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
  for (const Track& t : recording_.tracks) {
    if (const TrackRow* row = RowAt(recording_, &t, result.frame_id())) {
      ++lanes_[row->lane].vehicles;
    }
  }
  for (const v1::VehiclePrediction& p : result.predictions()) {
    const TrackRow* row =
        RowAt(recording_, recording_.FindTrack(p.vehicle_id()), result.frame_id());
    LaneCoverage* lane = row != nullptr ? &lanes_[row->lane] : nullptr;
    if (p.fallback()) {
      ++counts.fallback;
      if (lane != nullptr) ++lane->fallback;
      fallback_rmse_.Add(recording_, p.vehicle_id(), result.frame_id(), FuturePoints(p));
    } else {
      ++counts.model;
      if (lane != nullptr) ++lane->model;
      model_rmse_.Add(recording_, p.vehicle_id(), result.frame_id(), FuturePoints(p));
    }
  }
  counts.incomplete = result.incomplete_size();
  if (counts.model > 0 && !breaks_.empty() && breaks_.back().section < 0 &&
      breaks_.back().resumed_at < 0) {
    breaks_.back().resumed_at = result.frame_id();
  }
  ++models_[absl::StrCat(result.model().name(), " ", result.model().architecture(), " ",
                         result.model().version().substr(0, 12))];
  fallback_ += counts.fallback;
  frames_.push_back(counts);
}

LaneCoverage ReplayTally::coverage() const {
  LaneCoverage all;
  for (const auto& [lane, c] : lanes_) all += c;
  return all;
}

void ReplayTally::AddBreak(int64_t after_frame, int64_t lost, std::string why, int section) {
  breaks_.push_back(StreamBreak{after_frame, lost, std::move(why), -1, section});
}

}  // namespace trajpred::client
