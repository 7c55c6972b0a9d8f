#include "model/tracks/sumo_fcd_reader.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "absl/strings/str_cat.h"
#include "tests/tracks/synthetic_traffic.h"
#include "tests/util/gzip_testing.h"

namespace trajpred {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;
using testing::kMetresPerFoot;
using testing::LaneChangeTraffic;
using testing::RenderFcd;
using testing::SyntheticSumoLanes;
using testing::WriteTemp;

absl::StatusOr<SumoFcdFile> ReadText(const std::string& name, const std::string& xml,
                                     const SumoFcdOptions& options) {
  const std::string path = WriteTemp(name, xml);
  absl::StatusOr<SumoFcdFile> file = ReadSumoFcd(path, options);
  std::filesystem::remove(path);
  return file;
}

TEST(SumoFcdReaderTest, ReadsTheSameTracksAsTheNgsimRenderingOfTheSameTraffic) {
  const TrackFile ngsim = testing::ParseOrDie(testing::Render(LaneChangeTraffic(), {}));
  absl::StatusOr<SumoFcdFile> fcd =
      ReadText("fcd_same.xml", RenderFcd(LaneChangeTraffic(), 5.5), SyntheticSumoLanes(5.5));
  ASSERT_TRUE(fcd.ok()) << fcd.status();
  EXPECT_EQ(fcd->timesteps, 600);
  EXPECT_EQ(fcd->file.report.shape, TrackFileShape::kSumoFcd);
  EXPECT_EQ(fcd->file.report.data_lines, 81 * 600);
  EXPECT_EQ(fcd->file.report.rows_accepted, 81 * 600);
  EXPECT_EQ(fcd->file.report.tracks_dropped, 0);
  ASSERT_EQ(fcd->file.recordings.size(), 1u);
  const Recording& a = ngsim.recordings[0];
  const Recording& b = fcd->file.recordings[0];
  ASSERT_EQ(b.tracks.size(), a.tracks.size());
  ASSERT_EQ(b.rows.size(), a.rows.size());
  // Vehicles are numbered in order of first appearance: the convoy's 1–80, then 500 as 81.
  ASSERT_EQ(fcd->sumo_ids.size(), 81u);
  EXPECT_EQ(fcd->sumo_ids[0], "veh1");
  EXPECT_EQ(fcd->sumo_ids[80], "veh500");
  for (size_t t = 0; t < a.tracks.size(); ++t) {
    EXPECT_EQ(b.tracks[t].first_frame, a.tracks[t].first_frame);
    EXPECT_EQ(b.tracks[t].size, a.tracks[t].size);
    EXPECT_EQ(fcd->sumo_ids[b.tracks[t].vehicle_id - 1],
              absl::StrCat("veh", a.tracks[t].vehicle_id));
    for (int32_t f = a.tracks[t].first_frame; f <= a.tracks[t].last_frame(); ++f) {
      const TrackRow& ra = a.row(a.tracks[t], f);
      const TrackRow& rb = b.row(b.tracks[t], f);
      ASSERT_EQ(rb.lane, ra.lane) << "vehicle " << ra.vehicle_id << " frame " << f;
      ASSERT_NEAR(rb.x, ra.x, 1e-6);
      ASSERT_NEAR(rb.y, ra.y, 1e-6);
      ASSERT_EQ(rb.frame, f);
      ASSERT_EQ(rb.global_time_ms, int64_t{100} * f);
      ASSERT_EQ(rb.preceding, 0);
    }
  }
}

TEST(SumoFcdReaderTest, DropsTheTracksOfVehiclesWithProblems) {
  const std::string xml =
      "<fcd-export>\n"
      "<timestep time=\"0.00\">\n"
      "  <vehicle id=\"ok\" x=\"1\" y=\"-1.6\"/>\n"
      "  <vehicle id=\"teleported\" x=\"5\" y=\"-4.8\"/>\n"
      "  <vehicle id=\"twice\" x=\"9\" y=\"-8\"/>\n"
      "  <vehicle id=\"twice\" x=\"9\" y=\"-8\"/>\n"
      "  <vehicle id=\"median\" x=\"3\" y=\"0.4\"/>\n"
      "  <vehicle id=\"nan\" x=\"nan\" y=\"-1\"/>\n"
      "  <person id=\"p\" x=\"0\" y=\"0\"/>\n"
      "</timestep>\n"
      "<timestep time=\"0.10\">\n"
      "  <vehicle id=\"ok\" x=\"2\" y=\"-1.6\"/>\n"
      "  <vehicle id=\"twice\" x=\"10\" y=\"-8\"/>\n"
      "</timestep>\n"
      "<timestep time=\"0.20\">\n"
      "  <vehicle id=\"ok\" x=\"3\" y=\"-3.3\"/>\n"
      "  <vehicle id=\"teleported\" x=\"500\" y=\"-4.8\"/>\n"
      "</timestep>\n"
      "</fcd-export>\n";
  absl::StatusOr<SumoFcdFile> file = ReadText("fcd_problems.xml", xml, {});
  ASSERT_TRUE(file.ok()) << file.status();
  const TrackReadReport& r = file->file.report;
  EXPECT_EQ(r.data_lines, 10);
  EXPECT_EQ(r.rows_accepted, 3);
  EXPECT_EQ(r.rows_rejected, 7);
  EXPECT_THAT(r.dropped_vehicles, ElementsAre(2, 3, 4, 5));
  EXPECT_EQ(r.problem_counts.at("track_gap"), 1);
  EXPECT_EQ(r.problem_counts.at("repeated_row"), 1);
  EXPECT_EQ(r.problem_counts.at("off_corridor"), 1);
  EXPECT_EQ(r.problem_counts.at("bad_field"), 1);
  ASSERT_EQ(r.problems.size(), 4u);
  EXPECT_THAT(r.problems[0], HasSubstr(":6: vehicle 'twice' (3) appears twice in one timestep"));
  EXPECT_THAT(r.problems[1], HasSubstr(":7: vehicle 'median' (4) at y = 0.4 m is outside"));
  EXPECT_THAT(r.problems[2], HasSubstr(":8: vehicle 'nan' (5): x 'nan' is not a finite number"));
  EXPECT_THAT(r.problems[3], HasSubstr(":17: gap in the track of vehicle 'teleported' (2)"));
  ASSERT_EQ(file->file.recordings.size(), 1u);
  const Recording& rec = file->file.recordings[0];
  ASSERT_EQ(rec.tracks.size(), 1u);
  EXPECT_EQ(rec.tracks[0].vehicle_id, 1);
  // y = −1.6 m is lane 1, −3.3 m lane 2 (3.2 m lanes below the median at 0).
  EXPECT_EQ(rec.rows[0].lane, 1);
  EXPECT_EQ(rec.rows[2].lane, 2);
  EXPECT_NEAR(rec.rows[2].x, 3.3 / kMetresPerFoot, 1e-9);
  EXPECT_NEAR(rec.rows[2].y, 3 / kMetresPerFoot, 1e-9);

  SumoFcdOptions strict;
  strict.strict = true;
  absl::StatusOr<SumoFcdFile> failed = ReadText("fcd_problems_strict.xml", xml, strict);
  ASSERT_FALSE(failed.ok());
  EXPECT_THAT(failed.status().message(), HasSubstr(":6: vehicle 'twice' (3) appears twice"));
}

TEST(SumoFcdReaderTest, FileLevelErrorsNameTheFileAndLine) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"", ":1: not a SUMO FCD file: XML error: no element found"},
      {"Vehicle_ID,Frame_ID\n1,2\n", ":1: not a SUMO FCD file: XML error: syntax error"},
      {"<routes>\n<vehicle id=\"a\"/>\n</routes>\n",
       ":1: not a SUMO FCD file: the root element is <routes>, not <fcd-export>"},
      {"<fcd-export>\n<timestep time=\"0.00\">\n<vehicle id=\"a\" x=\"1\" y=\"-1\"/>\n",
       ":4: not a SUMO FCD file: XML error: no element found"},
      {"<fcd-export>\n<timestep time=\"0.00\"/>\n<timestep time=\"0.20\"/>\n</fcd-export>",
       ":3: timestep 0.20 s follows 0.0 s: every 0.1 s step is needed"},
      {"<fcd-export>\n<timestep time=\"0.05\"/>\n</fcd-export>",
       ":2: timestep 0.05 s is not a multiple of 0.1 s"},
      {"<fcd-export>\n<timestep time=\"-1\"/>\n</fcd-export>",
       ":2: timestep time '-1' is not a time in seconds >= 0"},
      {"<fcd-export>\n<timestep time=\"inf\"/>\n</fcd-export>",
       ":2: timestep time 'inf' is not a time in seconds >= 0"},
      {"<fcd-export>\n<timestep>\n</timestep></fcd-export>",
       ":2: timestep time '' is not a time in seconds >= 0"},
      {"<fcd-export>\n<timestep time=\"0\">\n<vehicle x=\"1\" y=\"-1\"/>\n</timestep>\n"
       "</fcd-export>",
       ":3: a <vehicle> without an id"},
  };
  for (const auto& [xml, message] : cases) {
    absl::StatusOr<SumoFcdFile> file = ReadText("fcd_bad.xml", xml, {});
    ASSERT_FALSE(file.ok()) << xml;
    EXPECT_TRUE(absl::IsInvalidArgument(file.status())) << file.status();
    EXPECT_THAT(file.status().message(), HasSubstr(message)) << xml;
    EXPECT_THAT(file.status().message(), HasSubstr("fcd_bad.xml")) << xml;
  }
  absl::StatusOr<SumoFcdFile> truncated = ReadText(
      "fcd_bad.xml.gz", testing::Gzip(RenderFcd(LaneChangeTraffic(), 0)).substr(0, 3000), {});
  ASSERT_FALSE(truncated.ok());
  EXPECT_THAT(truncated.status().message(), HasSubstr("fcd_bad.xml.gz: gzip data is truncated"));
  EXPECT_TRUE(absl::IsNotFound(ReadSumoFcd("/nonexistent/fcd.xml", {}).status()));
}

TEST(SumoFcdReaderTest, MoreRowsThanTheLimitIsRefused) {
  SumoFcdOptions o = SyntheticSumoLanes();
  o.max_rows = 1000;
  absl::StatusOr<SumoFcdFile> file =
      ReadText("fcd_limit.xml", RenderFcd(LaneChangeTraffic(), 0), o);
  ASSERT_FALSE(file.ok());
  EXPECT_TRUE(absl::IsResourceExhausted(file.status())) << file.status();
  EXPECT_THAT(file.status().message(), HasSubstr("more than 1000 vehicle rows, the limit"));
}

// FCD nests three levels; a few kilobytes of gzip of nested tags took gigabytes of expat's stack
// of open elements before the depth was bounded.
TEST(SumoFcdReaderTest, RefusesNestingDeeperThanEightLevels) {
  constexpr int kLevels = 100'000;
  std::string deep = "<fcd-export>\n";
  for (int i = 0; i < kLevels; ++i) deep += "<a>";
  for (int i = 0; i < kLevels; ++i) deep += "</a>";
  deep += "\n</fcd-export>\n";
  for (const bool gzipped : {false, true}) {
    absl::StatusOr<SumoFcdFile> file =
        ReadText("fcd_deep.xml", gzipped ? testing::Gzip(deep) : deep, {});
    ASSERT_FALSE(file.ok()) << gzipped;
    EXPECT_TRUE(absl::IsInvalidArgument(file.status())) << file.status();
    EXPECT_THAT(file.status().message(),
                HasSubstr("fcd_deep.xml:2: not a SUMO FCD file: elements nested more than 8 deep, "
                          "the limit (FCD nests 3)"));
  }
  // Eight levels are read, and the vehicle among them.
  absl::StatusOr<SumoFcdFile> eight =
      ReadText("fcd_eight.xml",
               "<fcd-export>\n<timestep time=\"0.00\">\n<vehicle id=\"a\" x=\"1\" y=\"-1\">"
               "<b><c><d><e><f/></e></d></c></b></vehicle>\n</timestep>\n</fcd-export>\n",
               {});
  ASSERT_TRUE(eight.ok()) << eight.status();
  EXPECT_EQ(eight->file.report.rows_accepted, 1);
}

constexpr size_t kMiB = size_t{1} << 20;

// Expat 2.5.0 rescans an unfinished token at every piece it is given, so a 40 MB comment took
// 14 s and a 1 GB one would take hours, before a token was bounded.
TEST(SumoFcdReaderTest, RefusesATokenThatRunsPastOneMebibyte) {
  const std::string head = "<fcd-export>\n<timestep time=\"0.00\">\n";
  const std::string tail = "\n</timestep>\n</fcd-export>\n";
  const std::string long_comment = "<!--" + std::string(3 * kMiB, 'x') + "-->";
  const std::string long_tag =
      "<vehicle id=\"a\" x=\"1\" y=\"-1\" pad=\"" + std::string(3 * kMiB, 'x') + "\"/>";
  for (const std::string& token : {long_comment, long_tag}) {
    for (const bool gzipped : {false, true}) {
      const std::string xml = head + token + tail;
      absl::StatusOr<SumoFcdFile> file =
          ReadText("fcd_long.xml", gzipped ? testing::Gzip(xml) : xml, {});
      ASSERT_FALSE(file.ok()) << token.substr(0, 8) << " " << gzipped;
      EXPECT_TRUE(absl::IsInvalidArgument(file.status())) << file.status();
      EXPECT_THAT(file.status().message(),
                  HasSubstr("fcd_long.xml:3: not a SUMO FCD file: an XML token (a tag, a comment "
                            "or a declaration) runs past 1048576 bytes, the limit"));
    }
  }
}

TEST(SumoFcdReaderTest, ReadsTokensOfOneMebibyteAcrossPieces) {
  // Each token is of exactly 1 MiB and starts half a MiB in, so that it spans two of the pieces
  // given to expat.
  const std::string head =
      "<fcd-export>\n<timestep time=\"0.00\">\n<!--" + std::string(kMiB / 2, ' ') + "-->\n";
  const std::string tail = "\n</timestep>\n</fcd-export>\n";
  const std::string comment = "<!--" + std::string(kMiB - 7, 'x') + "-->";
  std::string tag = "<vehicle id=\"a\" x=\"1\" y=\"-1\" pad=\"";
  tag += std::string(kMiB - tag.size() - 3, 'x') + "\"/>";
  ASSERT_EQ(comment.size(), kMiB);
  ASSERT_EQ(tag.size(), kMiB);
  for (const std::string& token : {comment + "<vehicle id=\"a\" x=\"1\" y=\"-1\"/>", tag}) {
    for (const bool gzipped : {false, true}) {
      const std::string xml = head + token + tail;
      absl::StatusOr<SumoFcdFile> file =
          ReadText("fcd_mib.xml", gzipped ? testing::Gzip(xml) : xml, {});
      ASSERT_TRUE(file.ok()) << file.status();
      EXPECT_EQ(file->file.report.rows_accepted, 1);
    }
  }
}

// FCD declares no entities. A chain of them, each naming the next, overflowed expat 2.5.0's stack
// (a crash) before declarations were refused.
TEST(SumoFcdReaderTest, RefusesEntityDeclarations) {
  constexpr int kEntities = 100'000;
  std::string chain = "<!DOCTYPE fcd-export [\n";
  absl::StrAppend(&chain, "<!ENTITY e", kEntities, " \"x\">\n");
  for (int i = kEntities - 1; i >= 0; --i) {
    absl::StrAppend(&chain, "<!ENTITY e", i, " \"&e", i + 1, ";\">\n");
  }
  chain += "]>\n<fcd-export>&e0;</fcd-export>\n";
  const std::string one =
      "<?xml version=\"1.0\"?>\n<!DOCTYPE fcd-export [\n<!ENTITY e \"x\">\n]>\n"
      "<fcd-export>&e;</fcd-export>\n";
  for (const std::string& xml : {chain, one}) {
    absl::StatusOr<SumoFcdFile> file = ReadText("fcd_entity.xml", xml, {});
    ASSERT_FALSE(file.ok());
    EXPECT_TRUE(absl::IsInvalidArgument(file.status())) << file.status();
    EXPECT_THAT(file.status().message(),
                HasSubstr(": not a SUMO FCD file: it declares an entity (FCD has no DTD)"));
  }
  // A DOCTYPE without entities, and the predefined ones, are still read.
  absl::StatusOr<SumoFcdFile> plain =
      ReadText("fcd_doctype.xml",
               "<!DOCTYPE fcd-export>\n<fcd-export>\n<timestep time=\"0.00\">\n"
               "<vehicle id=\"a&amp;b\" x=\"1\" y=\"-1\"/>\n</timestep>\n</fcd-export>\n",
               {});
  ASSERT_TRUE(plain.ok()) << plain.status();
  EXPECT_EQ(plain->sumo_ids, std::vector<std::string>{"a&b"});
}

}  // namespace
}  // namespace trajpred
