// What the results of a replay held, summed as they are read: results, frames the server skipped,
// frame errors, the models that answered, per answered frame the vehicles the model predicted,
// the fallback answered and the incomplete neighbourhoods, the coverage by lane (the vehicles the
// answered frames carried against the model's and the fallback's answers), the answers' bytes on
// the wire, the RMSE against the recording's own future (model and fallback apart), and each time
// a stream broke and when predictions resumed after it. The report (client/replay_report.h)
// prints it.
//
// Per-frame counts are kept frame by frame, not only summed, so that any ratio per frame (for
// instance against the vehicles the frame carried) can be derived from them.
#ifndef TRAJPRED_CLIENT_REPLAY_TALLY_H_
#define TRAJPRED_CLIENT_REPLAY_TALLY_H_

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "client/replay_rmse.h"
#include "model/tracks/ngsim_reader.h"
#include "trajpred/v1/stream.pb.h"

namespace trajpred::client {

// The bytes of one FrameResult as the server sent it (before unpacking), and of the parts that
// carry the predictions and the incomplete list in either wire form, each with its field's tag
// and length, so that typed and packed answers can be compared.
struct AnswerBytes {
  int64_t total = 0;
  int64_t predictions = 0;
  int64_t incomplete = 0;
  AnswerBytes& operator+=(const AnswerBytes& other);
};

// `result` must be as received: the packed parts still packed.
AnswerBytes AnswerBytesOf(const trajpred::v1::FrameResult& result);

// A stream's replica went away under it: after which answered frame, how many sent frames were
// never answered, why, and the first frame a later stream predicted with the model (-1: none
// yet). The next replica starts with no tracks, so predictions resume only once vehicles have 3 s
// of history again.
// With sections (client/replay_sections.h), `section` is the one whose stream broke and
// `resumed_at` the first frame that section's own vehicles were predicted by the model again;
// -1 for the replay's one stream.
struct StreamBreak {
  int64_t after_frame = 0;
  int64_t lost = 0;
  std::string why;
  int64_t resumed_at = -1;
  int section = -1;
};

// One answered frame (a result without a frame error).
struct FrameCounts {
  int64_t frame_id = 0;
  int64_t model = 0;       // predictions by the stream's model
  int64_t fallback = 0;    // predictions by its fallback model
  int64_t incomplete = 0;  // vehicles whose neighbourhood was incomplete
};

// The vehicles of one lane over every answered frame (vehicle-frames), and how many of them the
// stream's model and its fallback answered. The server answers with the fallback exactly the
// vehicles whose neighbourhood is incomplete but whose own 3 s history exists, so with a fallback
// model, model + fallback is the vehicles with their own history.
struct LaneCoverage {
  int64_t vehicles = 0;
  int64_t model = 0;
  int64_t fallback = 0;
  LaneCoverage& operator+=(const LaneCoverage& other);
};

class ReplayTally {
 public:
  // The recording replayed, whose future the predictions are scored against; it must outlive
  // the tally.
  explicit ReplayTally(const Recording& recording) : recording_(recording) {}

  // A result as the stream read it, unpacked (client/replay_stream.h unpacks it), and its size on
  // the wire before unpacking.
  void Add(const trajpred::v1::FrameResult& result, const AnswerBytes& wire_bytes);
  // A stream ended after frame `after_frame` with `lost` frames sent and never answered, because
  // of `why`; results added from now on are the next stream's. With `section` ≥ 0 the results
  // are merged from several streams, and the caller says when that section resumed (Resumed).
  void AddBreak(int64_t after_frame, int64_t lost, std::string why, int section = -1);
  // Break `index` (of breaks()) resumed at `frame`.
  void Resumed(size_t index, int64_t frame) { breaks_.at(index).resumed_at = frame; }

  int64_t results() const { return results_; }
  int64_t skipped() const { return skipped_; }
  int64_t errors() const { return errors_; }
  // The message of the first frame error; empty when none.
  const std::string& first_error() const { return first_error_; }
  // "NAME ARCHITECTURE VERSION" (the version's first 12 characters) → answered frames.
  const std::map<std::string, int64_t>& models() const { return models_; }
  // In the order the results were read.
  const std::vector<FrameCounts>& frames() const { return frames_; }
  int64_t fallback() const { return fallback_; }  // over every frame
  // By lane at the answered frame, as the recording has it: the frame's vehicles are the
  // recording's at that frame (what replay sent), so a vehicle the server left out of its answer
  // counts as unanswered; an answer for a vehicle the frame did not carry is not counted.
  const std::map<int32_t, LaneCoverage>& lanes() const { return lanes_; }
  // Every lane's summed.
  LaneCoverage coverage() const;
  const AnswerBytes& answer_bytes() const { return answer_bytes_; }
  const std::vector<StreamBreak>& breaks() const { return breaks_; }
  const HorizonRmse& model_rmse() const { return model_rmse_; }
  const HorizonRmse& fallback_rmse() const { return fallback_rmse_; }

 private:
  const Recording& recording_;
  int64_t results_ = 0;
  int64_t skipped_ = 0;
  int64_t errors_ = 0;
  std::string first_error_;
  std::map<std::string, int64_t> models_;
  std::vector<FrameCounts> frames_;
  int64_t fallback_ = 0;
  std::map<int32_t, LaneCoverage> lanes_;
  AnswerBytes answer_bytes_;
  std::vector<StreamBreak> breaks_;
  HorizonRmse model_rmse_;
  HorizonRmse fallback_rmse_;
};

}  // namespace trajpred::client

#endif  // TRAJPRED_CLIENT_REPLAY_TALLY_H_
