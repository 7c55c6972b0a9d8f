#include "model/tracks/ngsim_reader.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <ctime>
#include <random>
#include <tuple>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "tests/tracks/synthetic_traffic.h"
#include "tests/util/gzip_testing.h"

namespace trajpred {
namespace {

using testing::Changer;
using testing::Convoy;
using ::testing::HasSubstr;
using testing::ParseOrDie;
using testing::Render;
using testing::RenderOptions;
using testing::Shape;
using testing::Straight;

std::vector<testing::SyntheticVehicle> SmallTraffic() {
  return {Straight(3, 1, 10, 0, 19), Changer(5, 1, 2, 10, 40, 5, 24), Straight(9, 2, 0, 2, 30)};
}

void ExpectSmallTraffic(const TrackFile& file) {
  ASSERT_EQ(file.recordings.size(), 1u);
  const Recording& rec = file.recordings[0];
  ASSERT_EQ(rec.tracks.size(), 3u);
  EXPECT_EQ(rec.tracks[0].vehicle_id, 3);
  EXPECT_EQ(rec.tracks[1].vehicle_id, 5);
  EXPECT_EQ(rec.tracks[1].first_frame, 5);
  EXPECT_EQ(rec.tracks[1].last_frame(), 24);
  EXPECT_EQ(rec.tracks[2].size, 29u);
  EXPECT_EQ(rec.start_time_ms, 1118846980000);
  const TrackRow& r = rec.row(rec.tracks[1], 12);
  EXPECT_EQ(r.vehicle_id, 5);
  EXPECT_EQ(r.frame, 12);
  EXPECT_EQ(r.lane, 2);
  EXPECT_DOUBLE_EQ(r.x, 18.0);
  EXPECT_DOUBLE_EQ(r.y, 40 + 4.0 * 7);
  EXPECT_EQ(r.global_time_ms, 1118846980000 + 1200);
  EXPECT_EQ(file.report.rows_accepted, 20 + 20 + 29);
  EXPECT_EQ(file.report.rows_rejected, 0);
  EXPECT_TRUE(file.report.problems.empty());
  EXPECT_EQ(rec.FindTrack(9), &rec.tracks[2]);
  EXPECT_EQ(rec.FindTrack(4), nullptr);
}

TEST(NgsimReaderTest, ReadsHeaderlessText) {
  RenderOptions o;
  o.shape = Shape::kText;
  TrackFile file = ParseOrDie(Render(SmallTraffic(), o));
  EXPECT_EQ(file.report.shape, TrackFileShape::kNgsimText);
  ExpectSmallTraffic(file);
}

TEST(NgsimReaderTest, ReadsPeriodCsvWithOldSpellings) {
  TrackFile file = ParseOrDie(Render(SmallTraffic(), {}));
  EXPECT_EQ(file.report.shape, TrackFileShape::kNgsimPeriodCsv);
  ExpectSmallTraffic(file);
  // Preceding comes from the "Preceeding" column: vehicle 5 (lane 2 from frame 10, y 60 at
  // frame 15) is behind nobody in lane 2 but vehicle 9 (y 52 at frame 15 → 9 is behind).
  const Recording& rec = file.recordings[0];
  EXPECT_EQ(rec.row(rec.tracks[2], 15).preceding, 5);
  EXPECT_EQ(rec.row(rec.tracks[1], 15).following, 9);
}

TEST(NgsimReaderTest, ReadsCrlfLines) {
  RenderOptions o;
  o.crlf = true;
  ExpectSmallTraffic(ParseOrDie(Render(SmallTraffic(), o)));
}

TEST(NgsimReaderTest, ReadsGzipOfEveryShape) {
  for (Shape shape : {Shape::kText, Shape::kPeriodCsv, Shape::kCombinedCsv}) {
    RenderOptions o;
    o.shape = shape;
    ExpectSmallTraffic(ParseOrDie(testing::Gzip(Render(SmallTraffic(), o))));
  }
}

TEST(NgsimReaderTest, ReadsConcatenatedGzipMembers) {
  const std::string text = Render(SmallTraffic(), {});
  const size_t cut = text.size() / 2;
  ExpectSmallTraffic(
      ParseOrDie(testing::Gzip(text.substr(0, cut)) + testing::Gzip(text.substr(cut))));
}

TEST(NgsimReaderTest, TruncatedOrCorruptGzipIsAnError) {
  const std::string gz = testing::Gzip(Render(SmallTraffic(), {}));
  absl::StatusOr<TrackFile> cut = ParseNgsim("f.gz", gz.substr(0, gz.size() / 2), {});
  ASSERT_FALSE(cut.ok());
  EXPECT_THAT(cut.status().message(), HasSubstr("f.gz: gzip data is truncated"));
  std::string bad = gz;
  for (size_t i = 20; i < 40; ++i) bad[i] = static_cast<char>(~bad[i]);
  absl::StatusOr<TrackFile> corrupt = ParseNgsim("f.gz", bad, {});
  ASSERT_FALSE(corrupt.ok());
  EXPECT_THAT(corrupt.status().message(), HasSubstr("f.gz"));
}

TEST(NgsimReaderTest, GzipInflatingBeyondTheLimitIsRefusedNamingTheFile) {
  // 16 MiB of one byte repeated compresses about a thousandfold: a small bomb.
  const std::string bomb = testing::Gzip(std::string(size_t{16} << 20, '7'));
  ASSERT_LT(bomb.size(), size_t{64} << 10);
  NgsimReadOptions options;
  EXPECT_EQ(options.max_inflated_bytes, int64_t{2} << 30);
  options.max_inflated_bytes = int64_t{1} << 20;
  absl::StatusOr<TrackFile> file = ParseNgsim("bomb.gz", bomb, options);
  EXPECT_EQ(file.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_THAT(file.status().message(),
              HasSubstr("bomb.gz: gzip data inflates to more than the limit of 1048576 bytes"));
  // A file that inflates to exactly the limit is read.
  const std::string text = Render(SmallTraffic(), {});
  options.max_inflated_bytes = static_cast<int64_t>(text.size());
  ExpectSmallTraffic(ParseOrDie(testing::Gzip(text), options));
  options.max_inflated_bytes -= 1;
  EXPECT_EQ(ParseNgsim("f.gz", testing::Gzip(text), options).status().code(),
            absl::StatusCode::kResourceExhausted);
}

TEST(NgsimReaderTest, CombinedCsvKeepsOneLocationAndSplitsPeriods) {
  // The same vehicle ids in two periods 15 minutes apart, and an i-80 period in between.
  RenderOptions a, b, c;
  a.shape = b.shape = c.shape = Shape::kCombinedCsv;
  b.start_time_ms = a.start_time_ms + 15 * 60 * 1000;
  c.start_time_ms = a.start_time_ms + 7 * 60 * 1000;
  c.location = "i-80";
  const std::string first = Render(SmallTraffic(), a);
  std::string text = first;
  for (const RenderOptions* o : {&c, &b}) {
    const std::string more = Render(SmallTraffic(), *o);
    text += more.substr(more.find('\n') + 1);  // without its header
  }
  TrackFile file = ParseOrDie(text);
  EXPECT_EQ(file.report.shape, TrackFileShape::kNgsimCombinedCsv);
  EXPECT_EQ(file.report.rows_other_location, 69);
  ASSERT_EQ(file.recordings.size(), 2u);
  EXPECT_EQ(file.recordings[0].start_time_ms, a.start_time_ms);
  EXPECT_EQ(file.recordings[1].start_time_ms, b.start_time_ms);
  for (const Recording& rec : file.recordings) EXPECT_EQ(rec.tracks.size(), 3u);
  NgsimReadOptions i80;
  i80.location = "I-80";
  TrackFile other = ParseOrDie(text, i80);
  ASSERT_EQ(other.recordings.size(), 1u);
  EXPECT_EQ(other.recordings[0].start_time_ms, c.start_time_ms);
}

// One row in NGSIM's header-less text: vehicle `id` at frame 1, Global_Time `time_ms`.
std::string RowAt(int id, int64_t time_ms) {
  return absl::StrCat(id, " 1 1 ", time_ms, " 6 100 1 1 14 6 2 50 0 1 0 0 0 0\n");
}

// A row within the tolerance of two periods joins the one that began last.
TEST(NgsimReaderTest, ARowNearTwoPeriodsJoinsTheLaterOne) {
  const int64_t t = 1118846980100;
  const std::string text =
      RowAt(1, t) + RowAt(2, t + 70'000) + RowAt(3, t + 200'000) + RowAt(4, t + 35'000);
  TrackFile file = ParseOrDie(text);
  ASSERT_EQ(file.recordings.size(), 3u);
  EXPECT_EQ(file.recordings[0].tracks.size(), 1u);
  ASSERT_EQ(file.recordings[1].tracks.size(), 2u);
  EXPECT_EQ(file.recordings[1].tracks[1].vehicle_id, 4);
}

// Found while writing the fuzz target: with every row in a period of its own, the reader
// scanned every period so far for each row (10,000 rows took 11 s under ASan; 100,000 took 3 s
// of CPU in a release build, this test's 200,000 four times that). Each is found in
// O(log periods) now: well under a second.
TEST(NgsimReaderTest, ManyPeriodsAreReadInLinearithmicTime) {
  constexpr int kRows = 200'000;
  std::string text;
  for (int i = 0; i < kRows; ++i) text += RowAt(i + 1, 1118846980100 + int64_t{61'000} * i);
  const std::clock_t start = std::clock();
  TrackFile file = ParseOrDie(text);
  const double cpu_seconds = static_cast<double>(std::clock() - start) / CLOCKS_PER_SEC;
  ASSERT_EQ(file.recordings.size(), static_cast<size_t>(kRows));
  EXPECT_EQ(file.recordings[1].start_time_ms - file.recordings[0].start_time_ms, 61'000);
  EXPECT_LT(cpu_seconds, 3.0);
}

TEST(NgsimReaderTest, SortsUnsortedRows) {
  const std::string text = Render(SmallTraffic(), {});
  std::vector<std::string> lines = absl::StrSplit(text, '\n', absl::SkipEmpty());
  std::mt19937 rng(3);
  std::shuffle(lines.begin() + 1, lines.end(), rng);
  ExpectSmallTraffic(ParseOrDie(absl::StrJoin(lines, "\n")));
}

// The line of `text` (1-based) that holds vehicle `id` at frame `frame` in the CSV shape.
size_t LineOf(const std::string& text, int id, int frame) {
  std::vector<std::string> lines = absl::StrSplit(text, '\n');
  for (size_t i = 0; i < lines.size(); ++i) {
    if (absl::StartsWith(lines[i], absl::StrCat(id, ",", frame, ","))) return i + 1;
  }
  ADD_FAILURE() << "no line for " << id << " " << frame;
  return 0;
}

std::string ReplaceLine(const std::string& text, size_t line, const std::string& with) {
  std::vector<std::string> lines = absl::StrSplit(text, '\n');
  lines[line - 1] = with;
  return absl::StrJoin(lines, "\n");
}

std::string DeleteLine(const std::string& text, size_t line) {
  std::vector<std::string> lines = absl::StrSplit(text, '\n');
  lines.erase(lines.begin() + (line - 1));
  return absl::StrJoin(lines, "\n");
}

// In strict mode `text` fails with `message`; by default the track of vehicle 5 is dropped
// (`rows` of it), the problem counted under `kind`, and the other tracks are kept.
void ExpectProblem(const std::string& text, const std::string& kind, const std::string& message,
                   int64_t rejected_rows) {
  NgsimReadOptions strict;
  strict.strict = true;
  absl::StatusOr<TrackFile> s = ParseNgsim("synthetic.csv", text, strict);
  ASSERT_FALSE(s.ok()) << kind;
  EXPECT_THAT(s.status().message(), HasSubstr(message));
  TrackFile file = ParseOrDie(text);
  EXPECT_EQ(file.report.problem_counts[kind], 1) << kind;
  ASSERT_EQ(file.report.problems.size(), 1u);
  EXPECT_THAT(file.report.problems[0], HasSubstr(message));
  EXPECT_EQ(file.report.rows_rejected, rejected_rows);
  EXPECT_EQ(file.report.dropped_vehicles, std::vector<int32_t>{5});
  ASSERT_EQ(file.recordings.size(), 1u);
  ASSERT_EQ(file.recordings[0].tracks.size(), 2u);
  EXPECT_EQ(file.recordings[0].tracks[0].vehicle_id, 3);
  EXPECT_EQ(file.recordings[0].tracks[1].vehicle_id, 9);
}

TEST(NgsimReaderTest, ShortLineIsReportedWithItsLine) {
  const std::string text = Render(SmallTraffic(), {});
  const size_t line = LineOf(text, 5, 8);
  ExpectProblem(ReplaceLine(text, line, "5,8,20,1118846980800,6.000"), "malformed_line",
                absl::StrCat("synthetic.csv:", line, ": line has 5 fields, expected 18"), 20);
}

TEST(NgsimReaderTest, LongLineIsReportedWithItsLine) {
  const std::string text = Render(SmallTraffic(), {});
  const size_t line = LineOf(text, 5, 9);
  std::vector<std::string> lines = absl::StrSplit(text, '\n');
  ExpectProblem(ReplaceLine(text, line, lines[line - 1] + ",7"), "malformed_line",
                absl::StrCat("synthetic.csv:", line, ": line has 19 fields, expected 18"), 20);
}

TEST(NgsimReaderTest, NonNumericFieldIsReportedWithItsLineAndColumn) {
  const std::string text = Render(SmallTraffic(), {});
  const size_t line = LineOf(text, 5, 11);
  std::vector<std::string> fields =
      absl::StrSplit(std::vector<std::string>(absl::StrSplit(text, '\n'))[line - 1], ',');
  fields[4] = "6.0abc";
  ExpectProblem(ReplaceLine(text, line, absl::StrJoin(fields, ",")), "bad_field",
                absl::StrCat("synthetic.csv:", line, ": Local_X is not a number: '6.0abc'"), 20);
  fields[4] = "6.000";
  fields[9] = "wide";  // v_Width: not used, still checked
  ExpectProblem(ReplaceLine(text, line, absl::StrJoin(fields, ",")), "bad_field",
                absl::StrCat("synthetic.csv:", line, ": v_Width is not a number: 'wide'"), 20);
}

TEST(NgsimReaderTest, OutOfRangeFieldIsReportedWithItsLineAndColumn) {
  const std::string text = Render(SmallTraffic(), {});
  const size_t line = LineOf(text, 5, 11);
  const std::vector<std::string> good =
      absl::StrSplit(std::vector<std::string>(absl::StrSplit(text, '\n'))[line - 1], ',');
  for (auto [column, value, name] :
       std::initializer_list<std::tuple<int, const char*, const char*>>{
           {1, "-11", "Frame_ID"},
           {1, "99999999", "Frame_ID"},
           {3, "-1", "Global_Time"},
           {5, "1e300", "Local_Y"},
           {5, "inf", "Local_Y"},
           {13, "2147483647", "Lane_ID"},
           {14, "-3", "Preceeding"}}) {
    std::vector<std::string> fields = good;
    fields[column] = value;
    const bool parses = std::string(value) != "inf";
    ExpectProblem(ReplaceLine(text, line, absl::StrJoin(fields, ",")), "bad_field",
                  absl::StrCat("synthetic.csv:", line, ": ", name,
                               parses ? " is out of range: '" : " is not a number: '", value, "'"),
                  20);
  }
}

TEST(NgsimReaderTest, RepeatedRowIsReportedWithBothLines) {
  const std::string text = Render(SmallTraffic(), {});
  const size_t line = LineOf(text, 5, 12);
  std::vector<std::string> lines = absl::StrSplit(text, '\n');
  lines.insert(lines.begin() + line, lines[line - 1]);  // the same row again, on line + 1
  ExpectProblem(absl::StrJoin(lines, "\n"), "repeated_row",
                absl::StrCat("synthetic.csv:", line + 1,
                             ": repeated (Vehicle_ID 5, Frame_ID 12), first at line ", line),
                21);
}

TEST(NgsimReaderTest, GapIsReportedWithItsLine) {
  const std::string text = Render(SmallTraffic(), {});
  const size_t line = LineOf(text, 5, 14);
  ExpectProblem(
      DeleteLine(text, line), "track_gap",
      absl::StrCat("synthetic.csv:", line, ": gap in the track of vehicle 5: frame 13 (line ",
                   line - 1, ") is followed by frame 15"),
      19);
}

TEST(NgsimReaderTest, TimeStepOtherThan100MsIsReportedWithItsLine) {
  const std::string text = Render(SmallTraffic(), {});
  const size_t line = LineOf(text, 5, 16);
  std::vector<std::string> fields =
      absl::StrSplit(std::vector<std::string>(absl::StrSplit(text, '\n'))[line - 1], ',');
  fields[3] = "1118846981650";  // frame 16 should be ...981600
  ExpectProblem(ReplaceLine(text, line, absl::StrJoin(fields, ",")), "time_step",
                absl::StrCat("synthetic.csv:", line,
                             ": vehicle 5: Global_Time steps by 150 ms from frame 15 (line ",
                             line - 1, "), expected 100"),
                20);
}

TEST(NgsimReaderTest, HeaderlessTextErrorsNameTheLine) {
  RenderOptions o;
  o.shape = Shape::kText;
  std::string text = Render(SmallTraffic(), o);
  // Line 3 is vehicle 3, frame 2 (no header): cut it short.
  std::vector<std::string> lines = absl::StrSplit(text, '\n');
  lines[2] = "3 2 20";
  NgsimReadOptions strict;
  strict.strict = true;
  absl::StatusOr<TrackFile> s = ParseNgsim("us101.txt", absl::StrJoin(lines, "\n"), strict);
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(s.status().message(), HasSubstr("us101.txt:3: line has 3 fields, expected 18"));
}

TEST(NgsimReaderTest, BadHeadersAndEmptyFilesAreErrors) {
  EXPECT_THAT(ParseNgsim("e.csv", "", {}).status().message(), HasSubstr("e.csv: no data"));
  EXPECT_THAT(ParseNgsim("e.csv", "\n  \n", {}).status().message(), HasSubstr("no data"));
  EXPECT_THAT(ParseNgsim("h.csv", "Vehicle_ID,Frame_ID,Local_X\n1,2,3\n", {}).status().message(),
              HasSubstr("h.csv:1: header has no column 'global_time'"));
  EXPECT_THAT(ParseNgsim("d.csv", "Vehicle_ID,Vehicle_ID\n", {}).status().message(),
              HasSubstr("appears twice"));
  EXPECT_THAT(ParseNgsim("b.bin", std::string("\x01\x02\x00\x04", 4), {}).status().message(),
              HasSubstr("binary data"));
}

TEST(NgsimReaderTest, ProblemsBeyondTheCapAreCountedNotListed) {
  std::string text = Render(Convoy(1, 1, 1, 0, 150, 30, 0, 1), {});
  std::vector<std::string> lines = absl::StrSplit(text, '\n', absl::SkipEmpty());
  // The first row of every vehicle cut short: every track is dropped.
  for (size_t i = 1; i < lines.size(); i += 2)
    lines[i] = lines[i].substr(0, lines[i].find(',')) + ",2";
  TrackFile file = ParseOrDie(absl::StrJoin(lines, "\n"));
  EXPECT_EQ(file.report.problem_counts["malformed_line"], 150);
  EXPECT_EQ(file.report.problems.size(), kMaxReportedProblems);
  EXPECT_EQ(file.report.rows_rejected, 300);
  EXPECT_TRUE(file.recordings.empty());
}

// Property: whatever the bytes, parsing returns (a result or an error) without crashing, and a
// result never holds more rows than the input has lines.
TEST(NgsimReaderPropertyTest, RandomGarbageNeverCrashes) {
  std::mt19937_64 rng(42);
  const std::string alphabet = "0123456789.,-+eE \t\n\rVehicle_IDabc\x1f\x8b";
  for (int trial = 0; trial < 300; ++trial) {
    std::string bytes(rng() % 400, '\0');
    for (char& c : bytes) c = alphabet[rng() % alphabet.size()];
    if (trial % 3 == 0)
      bytes =
          "Vehicle_ID,Frame_ID,Global_Time,Local_X,Local_Y,Lane_ID,Preceding,Following\n" + bytes;
    absl::StatusOr<TrackFile> file = ParseNgsim("garbage", bytes, {});
    if (file.ok()) {
      EXPECT_LE(file->report.rows_accepted + file->report.rows_rejected, file->report.data_lines);
    }
  }
}

TEST(NgsimReaderPropertyTest, TruncationsAndMutationsNeverCrash) {
  const std::string text = Render(SmallTraffic(), {});
  const std::string gz = testing::Gzip(text);
  std::mt19937_64 rng(7);
  for (size_t len = 0; len <= text.size(); len += 7) {
    absl::StatusOr<TrackFile> file = ParseNgsim("cut", text.substr(0, len), {});
    if (file.ok()) {
      EXPECT_LE(file->report.rows_accepted, 69);
    }
  }
  // From 2 bytes on it is recognised as gzip, and every cut is refused.
  for (size_t len = 2; len < gz.size(); ++len) {
    absl::StatusOr<TrackFile> file = ParseNgsim("cut.gz", gz.substr(0, len), {});
    EXPECT_FALSE(file.ok()) << len;
  }
  for (int trial = 0; trial < 300; ++trial) {
    std::string bad = trial % 2 ? text : gz;
    for (int k = 0; k < 5; ++k) bad[rng() % bad.size()] = static_cast<char>(rng());
    absl::StatusOr<TrackFile> file = ParseNgsim("mutated", bad, {});
    if (file.ok()) {
      EXPECT_LE(file->report.rows_accepted, 69);
    }
  }
}

}  // namespace
}  // namespace trajpred
