#include "client/replay_progress.h"

#include <cstdio>
#include <regex>
#include <string>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace trajpred::client {
namespace {

namespace v1 = trajpred::v1;

std::string Contents(std::FILE* f) {
  std::fflush(f);
  std::rewind(f);
  std::string text;
  char buffer[512];
  for (size_t n; (n = std::fread(buffer, 1, sizeof(buffer), f)) > 0;) text.append(buffer, n);
  return text;
}

v1::FrameResult Result(int64_t frame) {
  v1::FrameResult r;
  r.set_frame_id(frame);
  return r;
}

// Frames 10–12 sent, answered: 10, 11 with an error, 12 after two skipped frames.
void Replay(ReplayProgress* progress) {
  for (int64_t f = 10; f <= 12; ++f) progress->Sent(f);
  progress->Read(Result(10));
  v1::FrameResult error = Result(11);
  error.mutable_error()->set_message("bad");
  progress->Read(error);
  v1::FrameResult skipping = Result(12);
  skipping.set_skipped_frames(2);
  progress->Read(skipping);
}

TEST(ReplayProgressTest, TheLastLineSaysWhatWasDone) {
  std::FILE* out = std::tmpfile();
  ASSERT_NE(out, nullptr);
  {
    ReplayProgress progress(out, ProgressStyle::kLines, 10, 3, 0);
    Replay(&progress);
    progress.Finish();
    EXPECT_GE(progress.LatencyMs(1.0), progress.LatencyMs(0.5));
    EXPECT_GE(progress.LatencyMs(0.5), 0);
  }
  const std::string text = Contents(out);
  std::fclose(out);
  EXPECT_TRUE(std::regex_search(
      text, std::regex(R"((^|\n)sent 3/3 frames, done in 0:0\d, predicted 2 \([\d.]+/s\), )"
                       R"(skipped 2, frame errors 1, latency p50 [\d.]+ ms p99 [\d.]+ ms\n$)")))
      << text;
}

// Off a terminal a replay at 1x ran minutes without a word; it now says how long at the start.
TEST(ReplayProgressTest, TheScheduleNoticeStatesTheDurationOfAFiniteRate) {
  // 1,201 frames 0.1 s apart: the last is sent 120 s after the first.
  EXPECT_EQ(ScheduleNotice(1201, 1, "1x"),
            "replaying 1201 frames at 1x: about 2:00 (--progress=on prints progress)\n");
  EXPECT_EQ(ScheduleNotice(1201, 4, "4x"),
            "replaying 1201 frames at 4x: about 0:30 (--progress=on prints progress)\n");
  EXPECT_EQ(ScheduleNotice(1, 1, "1x"),
            "replaying 1 frames at 1x: about 0:00 (--progress=on prints progress)\n");
  // max and lockstep have no schedule: nothing to state.
  EXPECT_EQ(ScheduleNotice(1201, 0, "max"), "");
}

TEST(ReplayProgressTest, NoneCountsWithoutPrinting) {
  std::FILE* out = std::tmpfile();
  ASSERT_NE(out, nullptr);
  ReplayProgress progress(out, ProgressStyle::kNone, 10, 3, 1);
  EXPECT_EQ(progress.LatencyMs(0.5), 0);  // nothing answered yet
  Replay(&progress);
  progress.Finish();
  EXPECT_EQ(Contents(out), "");
  EXPECT_GE(progress.LatencyMs(0.99), 0);
  std::fclose(out);
}

}  // namespace
}  // namespace trajpred::client
