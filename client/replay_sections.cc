#include "client/replay_sections.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <functional>
#include <limits>
#include <mutex>
#include <thread>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "client/replay_frames.h"
#include "model/core/scene_layout.h"

namespace trajpred::client {
namespace {

namespace v1 = trajpred::v1;

// The sections' results, gathered frame by frame and handed on merged, in frame order. Each
// section's results come in frame order but for frame errors, which may overtake an earlier
// frame's answer; a frame is merged once every section has answered it, lost it in a break or
// answered a later one (the server skipped it), or ended. Thread-safe.
class SectionMerger {
 public:
  SectionMerger(const FrameIndex& frames, const SectionPlan& plan, FrameRange range,
                ReplayProgress* progress, ReplayTally* tally, PredictionsWriter* out)
      : frames_(frames),
        plan_(plan),
        range_(range),
        n_(plan.sections()),
        progress_(progress),
        tally_(tally),
        out_(out),
        parts_(static_cast<size_t>(range.size()) * n_),
        state_(parts_.size(), kPending),
        bytes_(range.size()),
        done_through_(n_, int64_t{range.first} - 1),
        pending_break_(n_, -1),
        resume_from_(n_, 0),
        next_(range.first),
        halo_(plan) {}

  void Sent(int64_t frame_id) {
    std::lock_guard<std::mutex> lock(mu_);
    if (frame_id <= newest_sent_) return;
    newest_sent_ = frame_id;
    progress_->Sent(frame_id);  // when the first section writes it
  }

  absl::Status Take(int k, v1::FrameResult result, const AnswerBytes& wire_bytes) {
    const int64_t f = result.frame_id();
    if (f < range_.first || f > range_.last) return absl::OkStatus();
    KeepOwned(k, &result);
    std::lock_guard<std::mutex> lock(mu_);
    const size_t at = Index(f, k);
    const bool error = result.has_error();
    parts_[at] = std::move(result);
    state_[at] = kAnswered;
    bytes_[f - range_.first] += wire_bytes;
    // A frame error may come before an earlier frame's answer: only answers move the section on.
    if (!error) done_through_[k] = std::max(done_through_[k], f);
    return Emit();
  }

  void Break(int k, int64_t after_frame, int64_t sent_upto, std::string why) {
    std::lock_guard<std::mutex> lock(mu_);
    for (int64_t f = std::max<int64_t>(after_frame + 1, range_.first);
         f <= std::min<int64_t>(sent_upto, range_.last); ++f) {
      if (state_[Index(f, k)] == kPending) state_[Index(f, k)] = kLost;
    }
    done_through_[k] = std::max(done_through_[k], sent_upto);
    tally_->AddBreak(after_frame, sent_upto - after_frame, std::move(why), k);
    pending_break_[k] = static_cast<int64_t>(tally_->breaks().size()) - 1;
    resume_from_[k] = sent_upto + 1;
    status_.Update(Emit());
  }

  // Lockstep across the sections: frame f goes out once frame f − 1 is merged.
  bool AwaitMerged(int64_t f, const std::function<bool()>& abandoned) {
    std::unique_lock<std::mutex> lock(mu_);
    while (next_ < f) {
      // Lock order: mu_, then the stream's own (abandoned's); nothing takes them the other way.
      if (abandoned()) return false;
      // Timed: the stream ending does not notify merged_cv_.
      merged_cv_.wait_for(lock, std::chrono::milliseconds(20));
    }
    return true;
  }

  // Section k will deliver nothing more.
  void Ended(int k) {
    std::lock_guard<std::mutex> lock(mu_);
    done_through_[k] = range_.last;
    status_.Update(Emit());
  }

  absl::Status status() const {
    std::lock_guard<std::mutex> lock(mu_);
    return status_;
  }
  void Into(SectionsEnd* end) const {
    std::lock_guard<std::mutex> lock(mu_);
    end->partial_frames = partial_;
    end->halo_checked = halo_.checked();
    end->halo_violations = halo_.violations();
    if (halo_.violations() > 0) {
      end->first_violation_frame = halo_.first_violation_time_us() / kNgsimFrameUs;
      end->first_violation_vehicle = halo_.first_violation_vehicle();
    }
  }

 private:
  enum State : uint8_t { kPending, kAnswered, kLost };

  size_t Index(int64_t f, int k) const { return static_cast<size_t>(f - range_.first) * n_ + k; }

  bool Owns(int k, int64_t f, int32_t vehicle) const {
    const int i = frames_.Find(static_cast<int32_t>(f), vehicle);
    return i >= 0 && plan_.Owner(frames_.at(static_cast<int32_t>(f))[i].y * kMetresPerFoot) == k;
  }

  // Drops the answers for the vehicles section k does not own (its halo's), in place.
  void KeepOwned(int k, v1::FrameResult* r) const {
    const int64_t f = r->frame_id();
    auto keep = [&](auto* list) {
      int kept = 0;
      for (int i = 0; i < list->size(); ++i) {
        if (Owns(k, f, list->Get(i).vehicle_id())) list->SwapElements(i, kept++);
      }
      list->DeleteSubrange(kept, list->size() - kept);
    };
    keep(r->mutable_predictions());
    keep(r->mutable_incomplete());
  }

  // With mu_ held: every frame every section is done with, merged and handed on.
  absl::Status Emit() {
    const int64_t before = next_;
    absl::Status status = EmitFrames();
    if (next_ != before) merged_cv_.notify_all();
    return status;
  }

  absl::Status EmitFrames() {
    absl::Status status;
    const int64_t ready = *std::min_element(done_through_.begin(), done_through_.end());
    for (; next_ <= ready; ++next_) {
      const int64_t f = next_;
      int answered = 0;
      bool lost = false;
      for (int k = 0; k < n_; ++k) {
        answered += state_[Index(f, k)] == kAnswered;
        lost = lost || state_[Index(f, k)] == kLost;
      }
      metres_.clear();
      for (const VehicleState& v : frames_.at(static_cast<int32_t>(f))) {
        VehicleState m = v;
        m.x = v.x * kMetresPerFoot;
        m.y = v.y * kMetresPerFoot;
        metres_.push_back(m);
      }
      halo_.Check(metres_, f * kNgsimFrameUs, answered > 0);
      if (answered == 0) {
        // Lost frames are the breaks' to count; the others the server skipped.
        if (!lost) skipped_.push_back(f);
        continue;
      }
      if (answered < n_) ++partial_;
      Merge(f);
      progress_->Read(merged_);
      tally_->Add(merged_, bytes_[f - range_.first]);
      if (out_ != nullptr && status.ok()) status = out_->Add(merged_);
      skipped_.clear();
    }
    return status;
  }

  // With mu_ held: frame f's parts into merged_, the parts released.
  void Merge(int64_t f) {
    merged_.Clear();
    merged_.set_frame_id(f);
    merged_.set_time_us(f * kNgsimFrameUs);
    merged_.set_skipped_frames(static_cast<int64_t>(skipped_.size()));
    for (size_t i = 0; i < skipped_.size() && i < 64; ++i)
      merged_.add_skipped_frame_ids(skipped_[i]);
    for (int k = 0; k < n_; ++k) {
      if (state_[Index(f, k)] != kAnswered) continue;
      v1::FrameResult& part = parts_[Index(f, k)];
      if (part.has_error() && !merged_.has_error()) *merged_.mutable_error() = part.error();
      if (!merged_.has_model() && part.has_model()) *merged_.mutable_model() = part.model();
      merged_.set_tracked_vehicles(merged_.tracked_vehicles() + part.tracked_vehicles());
      // Frames before the break may still be merging: only the next stream's answers resume.
      if (pending_break_[k] >= 0 && f >= resume_from_[k]) {
        for (const v1::VehiclePrediction& p : part.predictions()) {
          if (!p.fallback()) {
            tally_->Resumed(static_cast<size_t>(pending_break_[k]), f);
            pending_break_[k] = -1;
            break;
          }
        }
      }
      // The messages move, not copied.
      while (!part.predictions().empty()) {
        merged_.mutable_predictions()->AddAllocated(part.mutable_predictions()->ReleaseLast());
      }
      while (!part.incomplete().empty()) {
        merged_.mutable_incomplete()->AddAllocated(part.mutable_incomplete()->ReleaseLast());
      }
      part = v1::FrameResult();
    }
    if (merged_.has_error()) {
      merged_.clear_predictions();
      merged_.clear_incomplete();
      return;
    }
    auto by_id = [](const auto* a, const auto* b) { return a->vehicle_id() < b->vehicle_id(); };
    std::sort(merged_.mutable_predictions()->pointer_begin(),
              merged_.mutable_predictions()->pointer_end(), by_id);
    std::sort(merged_.mutable_incomplete()->pointer_begin(),
              merged_.mutable_incomplete()->pointer_end(), by_id);
  }

  const FrameIndex& frames_;
  const SectionPlan& plan_;
  const FrameRange range_;
  const int n_;
  ReplayProgress* const progress_;
  ReplayTally* const tally_;
  PredictionsWriter* const out_;

  mutable std::mutex mu_;
  std::condition_variable merged_cv_;   // next_ moved on
  std::vector<v1::FrameResult> parts_;  // per frame and section
  std::vector<State> state_;
  std::vector<AnswerBytes> bytes_;  // per frame, over the sections
  std::vector<int64_t> done_through_;
  std::vector<int64_t> pending_break_;  // per section: its break awaiting a model answer
  std::vector<int64_t> resume_from_;    // per section: the first frame of its stream after it
  int64_t next_;                        // the next frame to merge
  int64_t newest_sent_ = std::numeric_limits<int64_t>::min();
  std::vector<int64_t> skipped_;  // since the last merged frame, answered by no section
  int64_t partial_ = 0;
  HaloCheck halo_;
  std::vector<VehicleState> metres_;
  v1::FrameResult merged_;
  absl::Status status_;
};

// One section's stream into the merger.
class SectionSink final : public StreamSink {
 public:
  SectionSink(SectionMerger* merger, int k) : merger_(merger), k_(k) {}
  void Sent(int64_t frame_id) override { merger_->Sent(frame_id); }
  absl::Status Take(v1::FrameResult result, const AnswerBytes& wire_bytes) override {
    return merger_->Take(k_, std::move(result), wire_bytes);
  }
  void Break(int64_t after_frame, int64_t sent_upto, std::string why) override {
    merger_->Break(k_, after_frame, sent_upto, std::move(why));
  }
  bool AwaitTurn(int64_t frame_id, const std::function<bool()>& abandoned) override {
    return merger_->AwaitMerged(frame_id, abandoned);
  }

 private:
  SectionMerger* const merger_;
  const int k_;
};

}  // namespace

SectionPlan::SectionPlan(int sections, double lo, double hi, double halo)
    : sections_(std::max(1, sections)),
      lo_(lo),
      hi_(std::max(lo, hi)),
      halo_(std::max(0.0, halo)),
      width_((hi_ - lo_) / sections_) {}

absl::StatusOr<SectionPlan> SectionPlan::ForFrames(const FrameIndex& frames, FrameRange range,
                                                   int sections, double halo) {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -lo;
  for (int32_t f = range.first; f <= range.last; ++f) {
    for (const VehicleState& v : frames.at(f)) {
      const double y = v.y * kMetresPerFoot;  // as NgsimSceneFrame streams it
      lo = std::min(lo, y);
      hi = std::max(hi, y);
    }
  }
  if (!(lo <= hi)) {
    return absl::InvalidArgumentError(absl::StrCat("frames ", range.first, "-", range.last,
                                                   " hold no vehicle to cut into sections"));
  }
  return SectionPlan(sections, lo, hi, halo);
}

int SectionPlan::Owner(double y) const {
  if (!(width_ > 0)) return 0;
  const double k = std::floor((y - lo_) / width_);
  if (!(k >= 0)) return 0;  // NaN included
  return k >= sections_ ? sections_ - 1 : static_cast<int>(k);
}

double SectionPlan::OwnedLo(int k) const { return k == 0 ? lo_ : lo_ + k * width_; }

double SectionPlan::OwnedHi(int k) const {
  return k == sections_ - 1 ? hi_ : lo_ + (k + 1) * width_;
}

double SectionPlan::SpanFrom(int k) const {
  return k == 0 ? -std::numeric_limits<double>::infinity() : OwnedLo(k) - halo_;
}

double SectionPlan::SpanTo(int k) const {
  return k == sections_ - 1 ? std::numeric_limits<double>::infinity() : OwnedHi(k) + halo_;
}

int64_t HaloCheck::Check(absl::Span<const VehicleState> frame, int64_t time_us, bool counted) {
  const int n = plan_.sections();
  const int count = static_cast<int>(frame.size());
  rows_.resize(count);
  for (int i = 0; i < count; ++i) {
    auto [it, added] = dense_.try_emplace(frame[i].id, static_cast<int>(dense_.size()));
    if (added) last_outside_.resize(last_outside_.size() + n, std::numeric_limits<int64_t>::min());
    rows_[i] = it->second;
    int64_t* outside = last_outside_.data() + static_cast<size_t>(it->second) * n;
    for (int k = 0; k < n; ++k) {
      if (!plan_.InSpan(k, frame[i].y)) outside[k] = time_us;
    }
  }
  if (!counted) return 0;
  const FrameNeighbours search(frame);
  int64_t found = 0;
  for (int i = 0; i < count; ++i) {
    const int owner = plan_.Owner(frame[i].y);
    const Neighbours nb = search.At(i, NeighbourMode::kGeometric);
    bool inside = true;
    for (int s = 0; s < kSlots && inside; ++s) {
      const int j = nb.index[s];
      if (j == kNoVehicle) continue;
      const int64_t last = last_outside_[static_cast<size_t>(rows_[j]) * n + owner];
      inside = last < time_us - kHaloWindowUs;
    }
    if (!inside) {
      if (violations_ + found == 0) {
        first_time_us_ = time_us;
        first_vehicle_ = frame[i].id;
      }
      ++found;
    }
  }
  checked_ += count;
  violations_ += found;
  return found;
}

absl::StatusOr<SectionsEnd> ReplaySections(const std::vector<StreamTarget>& targets,
                                           const FrameIndex& frames, const SectionPlan& plan,
                                           const StreamReplayOptions& options,
                                           ReplayProgress* progress, ReplayTally* tally,
                                           PredictionsWriter* out) {
  const int n = plan.sections();
  if (static_cast<int>(targets.size()) != n) {
    return absl::InvalidArgumentError(
        absl::StrCat(n, " sections need as many targets, got ", targets.size()));
  }
  SectionMerger merger(frames, plan, options.frames, progress, tally, out);
  SectionsEnd result;
  result.vehicles_sent.assign(n, 0);
  result.frames_sent.assign(n, 0);
  std::vector<std::unique_ptr<SectionSink>> sinks;
  std::vector<std::function<v1::SceneFrame(int32_t)>> sources;
  for (int k = 0; k < n; ++k) {
    sinks.push_back(std::make_unique<SectionSink>(&merger, k));
    // Called by section k's writer alone (one at a time: a reconnect joins the last one first).
    sources.push_back([&, k](int32_t f) {
      v1::SceneFrame frame =
          NgsimSceneFrame(frames, f, options.packed, plan.SpanFrom(k), plan.SpanTo(k));
      result.vehicles_sent[k] +=
          options.packed ? frame.packed_vehicles().count() : frame.vehicles_size();
      ++result.frames_sent[k];
      return frame;
    });
  }
  std::vector<absl::StatusOr<StreamEnd>> ends(n, absl::UnknownError("not run"));
  std::vector<std::thread> threads;
  for (int k = 0; k < n; ++k) {
    threads.emplace_back([&, k] {
      ends[k] = ReplayStreamTo(targets[k], sources[k], options, sinks[k].get());
      merger.Ended(k);
    });
  }
  for (std::thread& t : threads) t.join();
  for (int k = 0; k < n; ++k) {
    if (!ends[k].ok()) {
      return absl::Status(ends[k].status().code(),
                          absl::StrCat("section ", k, ": ", ends[k].status().message()));
    }
  }
  StreamEnd& end = result.end;
  end.newest_answered = options.frames.last;
  for (int k = 0; k < n; ++k) {
    const StreamEnd& e = *ends[k];
    if (end.status.ok() && !e.status.ok()) end.status = e.status;
    if (end.results_status.ok() && !e.results_status.ok()) end.results_status = e.results_status;
    end.newest_answered = std::min(end.newest_answered, e.newest_answered);
    result.sections.push_back(e);
  }
  if (end.results_status.ok()) end.results_status = merger.status();
  merger.Into(&result);
  return result;
}

std::string SectionsReport(const SectionPlan& plan, const SectionsEnd& end) {
  std::string out =
      absl::StrFormat("sections %d of y %.1f-%.1f m (%.1f m each), halo %.1f m\n", plan.sections(),
                      plan.lo(), plan.hi(), (plan.hi() - plan.lo()) / plan.sections(), plan.halo());
  for (int k = 0; k < plan.sections(); ++k) {
    const double per_frame =
        end.frames_sent[k] > 0 ? static_cast<double>(end.vehicles_sent[k]) / end.frames_sent[k] : 0;
    absl::StrAppendFormat(&out, "  section %d owns y %.1f-%.1f m: %.1f vehicles sent per frame", k,
                          plan.OwnedLo(k), plan.OwnedHi(k), per_frame);
    if (k < static_cast<int>(end.sections.size()) && !end.sections[k].replicas.empty()) {
      absl::StrAppend(&out, ", streams on ", absl::StrJoin(end.sections[k].replicas, " then "));
    }
    absl::StrAppend(&out, "\n");
  }
  absl::StrAppendFormat(&out, "frames answered by only some sections %d\n", end.partial_frames);
  absl::StrAppendFormat(&out,
                        "halo check: %d of %d vehicle-frames with a neighbour or a history outside "
                        "their section's span",
                        end.halo_violations, end.halo_checked);
  if (end.halo_violations > 0) {
    absl::StrAppendFormat(&out,
                          " (first: vehicle %d at frame %d); their answers may differ from one "
                          "stream's: raise --halo_m",
                          end.first_violation_vehicle, end.first_violation_frame);
  }
  absl::StrAppend(&out, "\n");
  return out;
}

}  // namespace trajpred::client
