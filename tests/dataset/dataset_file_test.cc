#include "model/dataset/dataset_file.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>

#include "model/dataset/provenance.h"
#include "model/weights/sha256.h"

namespace trajpred {
namespace {

Dataset MakeDataset(int pieces) {
  Dataset d;
  d.sources = {{"a.csv", std::string(64, 'a')}, {"b.txt.gz", std::string(64, 'b')}};
  d.options = {{"lanes", "1-4"}, {"split", "random"}, {"seed", "7"}};
  for (int i = 0; i < pieces; ++i) {
    PieceInfo p;
    p.source = i % 2;
    p.period = i % 3;
    p.vehicle_id = 100 + i;
    p.frame = 1000 + 10 * i;
    p.lane_change_frame = i == 0 ? -1 : 1200 + i;
    p.split = i % 3 == 0 ? Split::kTest : Split::kTrain;
    for (int s = 0; s < kSlots; ++s) p.neighbour_ids[s] = s == kEgoSlot ? p.vehicle_id : 50 + s;
    d.pieces.push_back(p);
    for (size_t k = 0; k < kSceneFloats; ++k) d.scenes.push_back(0.25f * k - i);
    for (size_t k = 0; k < kFutureFloats; ++k) d.futures.push_back(1.5f * k + i);
  }
  return d;
}

// The dataset's identity is its pieces: not where its inputs were, not how it was described.
TEST(DatasetFileTest, Sha256DependsOnThePiecesOnly) {
  const Dataset d = MakeDataset(5);
  const std::string sha = DatasetSha256(d);
  EXPECT_EQ(sha.size(), 64u);
  Dataset renamed = d;
  renamed.sources[0].path = "/elsewhere/a.csv";
  renamed.options["lanes"] = "1-5";
  EXPECT_EQ(DatasetSha256(renamed), sha);
  EXPECT_NE(*SerializeDataset(renamed), *SerializeDataset(d));  // while the files differ
  Dataset resplit = d;
  resplit.pieces[1].split = Split::kTest;
  EXPECT_NE(DatasetSha256(resplit), sha);
  Dataset moved = d;
  moved.futures[7] += 1;
  EXPECT_NE(DatasetSha256(moved), sha);
  Dataset relabelled = d;
  relabelled.pieces[2].neighbour_ids[0] = 9;
  EXPECT_NE(DatasetSha256(relabelled), sha);
  absl::StatusOr<Dataset> back = ParseDataset(*SerializeDataset(d));
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(DatasetSha256(*back), sha);
}

TEST(DatasetFileTest, RejectsAPiecesSha256ThatDoesNotMatch) {
  std::string bytes = *SerializeDataset(MakeDataset(3));
  const std::string sha = DatasetSha256(MakeDataset(3));
  const size_t at = bytes.find(sha);
  ASSERT_NE(at, std::string::npos);
  bytes[at] = bytes[at] == '0' ? '1' : '0';
  // Re-sealed, so that only the recorded pieces' SHA-256 is wrong.
  bytes = bytes.substr(0, bytes.size() - 64);
  bytes += Sha256Hex(bytes);
  absl::StatusOr<Dataset> back = ParseDataset(bytes);
  ASSERT_FALSE(back.ok());
  EXPECT_NE(back.status().message().find("pieces_sha256"), std::string::npos) << back.status();
}

TEST(DatasetFileTest, RoundTripsEveryField) {
  const Dataset d = MakeDataset(5);
  absl::StatusOr<std::string> bytes = SerializeDataset(d);
  ASSERT_TRUE(bytes.ok()) << bytes.status();
  absl::StatusOr<Dataset> back = ParseDataset(*bytes);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->scenes, d.scenes);
  EXPECT_EQ(back->futures, d.futures);
  EXPECT_EQ(back->options, d.options);
  ASSERT_EQ(back->sources.size(), 2u);
  EXPECT_EQ(back->sources[1].path, "b.txt.gz");
  EXPECT_EQ(back->sources[1].sha256, d.sources[1].sha256);
  ASSERT_EQ(back->size(), 5u);
  for (size_t i = 0; i < d.size(); ++i) {
    const PieceInfo& a = d.pieces[i];
    const PieceInfo& b = back->pieces[i];
    EXPECT_EQ(a.source, b.source);
    EXPECT_EQ(a.period, b.period);
    EXPECT_EQ(a.vehicle_id, b.vehicle_id);
    EXPECT_EQ(a.frame, b.frame);
    EXPECT_EQ(a.lane_change_frame, b.lane_change_frame);
    EXPECT_EQ(a.split, b.split);
    for (int s = 0; s < kSlots; ++s) EXPECT_EQ(a.neighbour_ids[s], b.neighbour_ids[s]);
  }
  EXPECT_EQ(back->scene(3)[7], d.scene(3)[7]);
  EXPECT_EQ(back->future(4)[19], d.future(4)[19]);
}

TEST(DatasetFileTest, EmptyDatasetRoundTrips) {
  Dataset d;
  absl::StatusOr<std::string> bytes = SerializeDataset(d);
  ASSERT_TRUE(bytes.ok());
  absl::StatusOr<Dataset> back = ParseDataset(*bytes);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->size(), 0u);
}

TEST(DatasetFileTest, WritesAndReadsAFile) {
  const std::string path = (std::filesystem::temp_directory_path() /
                            ("trajpred_dataset_file_test_" + std::to_string(::getpid()) + ".tpds"))
                               .string();
  ASSERT_TRUE(WriteDatasetFile(path, MakeDataset(3)).ok());
  absl::StatusOr<Dataset> back = ReadDatasetFile(path);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->size(), 3u);
  std::filesystem::remove(path);
  absl::StatusOr<Dataset> missing = ReadDatasetFile(path);
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find(path), std::string::npos);
}

TEST(DatasetFileTest, RefusesInconsistentDatasets) {
  Dataset d = MakeDataset(2);
  d.scenes.pop_back();
  EXPECT_FALSE(SerializeDataset(d).ok());
  d = MakeDataset(2);
  d.pieces[1].source = 2;
  EXPECT_FALSE(SerializeDataset(d).ok());
  d = MakeDataset(2);
  d.futures[3] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_FALSE(SerializeDataset(d).ok());
}

TEST(DatasetFileTest, EveryTruncationIsAnError) {
  const std::string bytes = *SerializeDataset(MakeDataset(2));
  for (size_t len = 0; len < bytes.size(); ++len) {
    absl::StatusOr<Dataset> d = ParseDataset(absl::string_view(bytes).substr(0, len));
    EXPECT_FALSE(d.ok()) << "truncated to " << len;
  }
  EXPECT_FALSE(ParseDataset(bytes + "x").ok());
}

TEST(DatasetFileTest, EveryFlippedByteIsAnError) {
  const std::string bytes = *SerializeDataset(MakeDataset(2));
  for (size_t i = 0; i < bytes.size(); ++i) {
    std::string bad = bytes;
    bad[i] ^= 0x20;
    EXPECT_FALSE(ParseDataset(bad).ok()) << "byte " << i;
  }
}

TEST(DatasetFileTest, NamesWhatIsWrong) {
  std::string bytes = *SerializeDataset(MakeDataset(1));
  std::string bad_magic = bytes;
  bad_magic[0] = 'X';
  EXPECT_NE(ParseDataset(bad_magic).status().message().find("magic"), std::string::npos);
  std::string bad_version = bytes;
  bad_version[8] = 9;
  EXPECT_NE(ParseDataset(bad_version).status().message().find("version 9"), std::string::npos);
  std::string bad_body = bytes;
  bad_body[bytes.size() - 70] ^= 1;
  EXPECT_NE(ParseDataset(bad_body).status().message().find("checksum"), std::string::npos);
  EXPECT_NE(ParseDataset(bytes.substr(0, bytes.size() - 4)).status().message().find("truncated"),
            std::string::npos);
}

}  // namespace
}  // namespace trajpred
