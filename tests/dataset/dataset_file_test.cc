#include "model/dataset/dataset_file.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>
#include <random>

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
    EXPECT_EQ(a.slots, b.slots);
    EXPECT_EQ(a.lane, b.lane);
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

// A dataset whose pieces have random slot masks (the ego always present; an empty slot with no
// vehicle, kNoNeighbourId, or with one whose history was short) and random lanes, with the
// empty slots' scene values zero as the builder writes them.
Dataset RandomMaskedDataset(std::mt19937_64& rng, int pieces) {
  Dataset d = MakeDataset(pieces);
  for (int i = 0; i < pieces; ++i) {
    PieceInfo& p = d.pieces[i];
    p.slots = static_cast<SlotMask>((rng() & kAllSlots) | SlotBit(kEgoSlot));
    p.lane = static_cast<int32_t>(rng() % 9);
    for (int s = 0; s < kSlots; ++s) {
      if (SlotPresent(p.slots, s)) continue;
      if (rng() % 2 == 0) p.neighbour_ids[s] = kNoNeighbourId;
      for (int k = 0; k < kHistoryPoints; ++k) {
        for (int c = 0; c < kCoords; ++c) d.scenes[i * kSceneFloats + SceneIndex(s, k, c)] = 0;
      }
    }
  }
  return d;
}

// Property: any dataset with slot masks round-trips with its masks and lanes, and writing what
// was read gives the same bytes.
TEST(DatasetFileTest, MasksAndLanesRoundTrip) {
  std::mt19937_64 rng(22);
  for (int trial = 0; trial < 200; ++trial) {
    const Dataset d = RandomMaskedDataset(rng, 1 + static_cast<int>(rng() % 12));
    absl::StatusOr<std::string> bytes = SerializeDataset(d);
    ASSERT_TRUE(bytes.ok()) << bytes.status();
    absl::StatusOr<Dataset> back = ParseDataset(*bytes);
    ASSERT_TRUE(back.ok()) << back.status();
    ASSERT_EQ(back->size(), d.size());
    for (size_t i = 0; i < d.size(); ++i) {
      EXPECT_EQ(back->pieces[i].slots, d.pieces[i].slots) << trial << " " << i;
      EXPECT_EQ(back->pieces[i].lane, d.pieces[i].lane) << trial << " " << i;
    }
    EXPECT_EQ(back->scenes, d.scenes);
    EXPECT_EQ(SlotMasksOf(*back), SlotMasksOf(d));
    EXPECT_EQ(*SerializeDataset(*back), *bytes);
    EXPECT_EQ(DatasetSha256(*back), DatasetSha256(d));
  }
}

// Property: the identity of a dataset with empty slots depends on every mask; a complete
// dataset's identity has no mask in it, and the lanes are in no identity.
TEST(DatasetFileTest, IdentityHoldsTheMasksOfIncompleteDatasetsOnly) {
  std::mt19937_64 rng(5);
  for (int trial = 0; trial < 100; ++trial) {
    Dataset d = RandomMaskedDataset(rng, 2 + static_cast<int>(rng() % 8));
    const size_t i = rng() % d.size();
    d.pieces[i].slots = static_cast<SlotMask>(kAllSlots & ~SlotBit(0));
    d.pieces[i].neighbour_ids[0] = 50;
    const std::string sha = DatasetSha256(d);
    Dataset other = d;
    other.pieces[i].slots = kAllSlots & ~SlotBit(1);
    other.pieces[i].neighbour_ids[1] = 51;
    EXPECT_NE(DatasetSha256(other), sha) << trial;
    Dataset relaned = d;
    relaned.pieces[i].lane += 1;
    EXPECT_EQ(DatasetSha256(relaned), sha) << trial;
  }
  Dataset complete = MakeDataset(4);
  const std::string sha = DatasetSha256(complete);
  EXPECT_TRUE(SlotMasksOf(complete).empty());
  complete.pieces[1].lane = 3;
  EXPECT_EQ(DatasetSha256(complete), sha);
}

// Property: a mask that does not fit its piece is refused by the writer and, written anyway
// (the file re-sealed), by the reader, naming the piece.
TEST(DatasetFileTest, RefusesMasksThatDoNotFitTheirPiece) {
  const Dataset good = MakeDataset(3);
  const std::string bytes = *SerializeDataset(good);
  // The mask of piece 1 sits after its 15 other ints, in records that follow the header.
  uint64_t header_len;
  std::memcpy(&header_len, bytes.data() + 16, sizeof(header_len));
  const size_t mask_at = 24 + header_len + (17 * 1 + 15) * sizeof(int32_t);
  std::mt19937_64 rng(9);
  for (int trial = 0; trial < 200; ++trial) {
    Dataset bad = good;
    int32_t mask;
    SlotMask writable = kAllSlots;  // what the file is written with, before it is overwritten
    if (trial == 0) {
      mask = kAllSlots & ~SlotBit(kEgoSlot);  // the ego empty
    } else if (trial == 1) {
      mask = kAllSlots | 0x200;  // a tenth slot
    } else if (trial == 2) {
      mask = -1;
    } else {
      // A slot with no vehicle marked present.
      const int slot = static_cast<int>(rng() % kSlots);
      if (slot == kEgoSlot) continue;
      bad.pieces[1].neighbour_ids[slot] = kNoNeighbourId;
      mask = static_cast<int32_t>((rng() & kAllSlots) | SlotBit(kEgoSlot) | SlotBit(slot));
      writable = kAllSlots & ~SlotBit(slot);
    }
    bad.pieces[1].slots = static_cast<SlotMask>(mask);
    EXPECT_FALSE(SerializeDataset(bad).ok()) << trial;
    bad.pieces[1].slots = writable;
    std::string written = *SerializeDataset(bad);
    std::memcpy(written.data() + mask_at, &mask, sizeof(mask));
    written = written.substr(0, written.size() - 64);
    written += Sha256Hex(written);
    absl::StatusOr<Dataset> back = ParseDataset(written);
    ASSERT_FALSE(back.ok()) << trial;
    EXPECT_NE(back.status().message().find("piece 1"), std::string::npos) << back.status();
  }
}

// A file as version 1 wrote it: 15 ints per piece, no mask, no lane.
std::string VersionOneFile(const Dataset& d) {
  std::string body;
  auto append = [&body](const void* p, size_t n) { body.append(static_cast<const char*>(p), n); };
  for (const PieceInfo& p : d.pieces) {
    const int32_t ints[6] = {
        static_cast<int32_t>(p.source), p.period, p.vehicle_id, p.frame, p.lane_change_frame,
        static_cast<int32_t>(p.split)};
    append(ints, sizeof(ints));
    append(p.neighbour_ids, sizeof(p.neighbour_ids));
  }
  append(d.scenes.data(), d.scenes.size() * sizeof(float));
  append(d.futures.data(), d.futures.size() * sizeof(float));
  size_t train = 0;
  for (const PieceInfo& p : d.pieces) train += p.split == Split::kTrain;
  nlohmann::json header = {{"format", "trajpred-dataset"},
                           {"version", 1},
                           {"pieces", d.size()},
                           {"train", train},
                           {"test", d.size() - train},
                           {"scene_floats", kSceneFloats},
                           {"future_floats", kFutureFloats},
                           {"units", "ft"},
                           {"sources", nlohmann::json::array()},
                           {"options", d.options},
                           {"pieces_sha256", Sha256Hex(body)}};
  for (const DatasetSource& s : d.sources) {
    header["sources"].push_back({{"path", s.path}, {"sha256", s.sha256}});
  }
  const std::string text = header.dump();
  std::string out = "TRAJPDS\n";
  const uint32_t version = 1, zero = 0;
  const uint64_t length = text.size();
  out.append(reinterpret_cast<const char*>(&version), 4);
  out.append(reinterpret_cast<const char*>(&zero), 4);
  out.append(reinterpret_cast<const char*>(&length), 8);
  out += text + body;
  return out + Sha256Hex(out);
}

// Version 1 knew complete scenes alone: a piece with a slot without a vehicle is refused on
// reading, as the writer refuses it, rather than read as a complete scene it cannot write.
TEST(DatasetFileTest, RefusesAVersionOnePieceWithAnEmptySlot) {
  Dataset d = MakeDataset(3);
  d.pieces[1].neighbour_ids[7] = kNoNeighbourId;
  absl::StatusOr<Dataset> back = ParseDataset(VersionOneFile(d));
  ASSERT_FALSE(back.ok());
  EXPECT_EQ(back.status().code(), absl::StatusCode::kDataLoss);  // as every malformed record
  EXPECT_NE(back.status().message().find("piece 1: slot 8 has no vehicle"), std::string::npos)
      << back.status();
}

TEST(DatasetFileTest, ReadsVersionOneFilesAsCompleteScenesWithUnknownLanes) {
  const Dataset d = MakeDataset(4);
  const std::string old = VersionOneFile(d);
  absl::StatusOr<Dataset> back = ParseDataset(old);
  ASSERT_TRUE(back.ok()) << back.status();
  ASSERT_EQ(back->size(), 4u);
  for (const PieceInfo& p : back->pieces) {
    EXPECT_EQ(p.slots, kAllSlots);
    EXPECT_EQ(p.lane, 0);
  }
  EXPECT_EQ(back->scenes, d.scenes);
  EXPECT_EQ(back->futures, d.futures);
  EXPECT_TRUE(SlotMasksOf(*back).empty());
  // The identity is the one version 1 recorded, and rewriting (as version 2) keeps it.
  EXPECT_EQ(DatasetSha256(*back), DatasetSha256(d));
  const std::string rewritten = *SerializeDataset(*back);
  EXPECT_EQ(rewritten[8], static_cast<char>(kDatasetFileVersion));
  EXPECT_EQ(DatasetSha256(*ParseDataset(rewritten)), DatasetSha256(d));
  // Version 1's checks still hold: every truncation is an error.
  for (size_t len = 0; len < old.size(); len += 7) {
    EXPECT_FALSE(ParseDataset(absl::string_view(old).substr(0, len)).ok()) << len;
  }
}

}  // namespace
}  // namespace trajpred
