// `trajpred merge` end to end: the file it writes through the dataset module (checksum, pieces,
// splits, sources and the provenance of its inputs), the speed band, and its errors.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "model/dataset/dataset_file.h"
#include "model/dataset/piece_statistics.h"
#include "model/dataset/provenance.h"
#include "model/training/synthetic_dataset.h"
#include "tests/train/trajpred_cli.h"
#include "util/file_io.h"

namespace trajpred {
namespace {

using ::testing::HasSubstr;
using testing::Slurp;

constexpr char kShaA[] = "aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa";
constexpr char kShaB[] = "bbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbb";

bool SamePiece(const Dataset& a, size_t i, const Dataset& b, size_t j) {
  const PieceInfo &p = a.pieces[i], &q = b.pieces[j];
  return p.vehicle_id == q.vehicle_id && p.frame == q.frame && p.split == q.split &&
         p.lane_change_frame == q.lane_change_frame &&
         std::equal(a.scene(i), a.scene(i) + kSceneFloats, b.scene(j)) &&
         std::equal(a.future(i), a.future(i) + kFutureFloats, b.future(j));
}

class MergeCommandTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::FreshTestDirectory();
    // a: one source; b: its own and a's (the same file under another name), pieces of both.
    a_ = SyntheticDataset(40, 1, 0.3, 4);
    a_.sources = {{"a.csv", kShaA}};
    b_ = SyntheticDataset(30, 2, 0.5, 3);
    b_.sources = {{"b.csv", kShaB}, {"copy-of-a.csv", kShaA}};
    for (size_t i = 0; i < b_.size(); i += 2) b_.pieces[i].source = 1;
    ASSERT_TRUE(WriteDatasetFile(Path("a.tpds"), a_).ok());
    ASSERT_TRUE(WriteDatasetFile(Path("b.tpds"), b_).ok());
  }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  int Run(const std::string& args) { return testing::RunTrajpred("merge " + args, dir_); }

  std::filesystem::path dir_;
  Dataset a_, b_;
};

TEST_F(MergeCommandTest, KeepsEveryPieceItsSplitAndWhereItCameFrom) {
  ASSERT_EQ(Run(absl::StrCat("--datasets=", Path("a.tpds"), ",", Path("b.tpds"),
                             " --out=", Path("m.tpds"))),
            0)
      << Slurp(dir_ / "err");
  absl::StatusOr<Dataset> m = ReadDatasetFile(Path("m.tpds"));
  ASSERT_TRUE(m.ok()) << m.status();
  ASSERT_EQ(m->size(), 70u);
  for (size_t i = 0; i < a_.size(); ++i) {
    EXPECT_TRUE(SamePiece(*m, i, a_, i)) << i;
    EXPECT_EQ(m->pieces[i].source, 0u) << i;
  }
  // b's sources renumbered: its own file is new (1), a's copy is a's (0).
  for (size_t i = 0; i < b_.size(); ++i) {
    EXPECT_TRUE(SamePiece(*m, 40 + i, b_, i)) << i;
    EXPECT_EQ(m->pieces[40 + i].source, b_.pieces[i].source == 1 ? 0u : 1u) << i;
  }
  ASSERT_EQ(m->sources.size(), 2u);
  EXPECT_EQ(m->sources[0].sha256, kShaA);
  EXPECT_EQ(m->sources[0].path, "a.csv");
  EXPECT_EQ(m->sources[1].sha256, kShaB);

  // The inputs by a path that is not this machine's and by their identities, their options
  // under their number.
  EXPECT_EQ(m->options.at("builder"), "trajpred merge");
  EXPECT_EQ(m->options.at("inputs"),
            absl::StrCat(RecordedPath(Path("a.tpds")), ",", RecordedPath(Path("b.tpds"))));
  EXPECT_EQ(m->options.at("inputs"), "a.tpds,b.tpds");
  EXPECT_EQ(m->options.at("inputs_pieces_sha256"),
            absl::StrCat(DatasetSha256(a_), ",", DatasetSha256(b_)));
  EXPECT_EQ(m->options.at("input1.synthetic_seed"), "1");
  EXPECT_EQ(m->options.at("input2.synthetic_seed"), "2");
  EXPECT_FALSE(m->options.count("speed_m_s"));

  const size_t train = 28 + 15;
  EXPECT_THAT(Slurp(dir_ / "err"),
              HasSubstr(absl::StrCat("70 pieces (train ", train, ", test ", 70 - train,
                                     ") from 2 files, 2 sources, written to ", Path("m.tpds"),
                                     ", SHA-256 ", DatasetSha256(*m))));
}

TEST_F(MergeCommandTest, OneInputIsTheSamePieces) {
  ASSERT_EQ(Run(absl::StrCat("--datasets=", Path("a.tpds"), " --out=", Path("m.tpds"))), 0)
      << Slurp(dir_ / "err");
  absl::StatusOr<Dataset> m = ReadDatasetFile(Path("m.tpds"));
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(DatasetSha256(*m), DatasetSha256(a_));
}

TEST_F(MergeCommandTest, SpeedBandKeepsThePiecesWhoseEgoDrivesInIt) {
  for (const char* band : {"15-", "-15", "12-18"}) {
    SCOPED_TRACE(band);
    ASSERT_EQ(Run(absl::StrCat("--datasets=", Path("a.tpds"), ",", Path("b.tpds"),
                               " --out=", Path("m.tpds"), " --speed=", band)),
              0)
        << Slurp(dir_ / "err");
    absl::StatusOr<Dataset> m = ReadDatasetFile(Path("m.tpds"));
    ASSERT_TRUE(m.ok()) << m.status();
    const SpeedBand kept = *ParseSpeedBand(band);
    size_t at = 0;
    for (const Dataset* input : {&a_, &b_}) {
      for (size_t i = 0; i < input->size(); ++i) {
        if (!kept.Contains(EgoSpeedMs(input->scene(i)))) continue;
        ASSERT_LT(at, m->size());
        EXPECT_TRUE(SamePiece(*m, at, *input, i)) << i;
        ++at;
      }
    }
    EXPECT_EQ(at, m->size());
    EXPECT_GT(m->size(), 0u);
    EXPECT_LT(m->size(), 70u);  // the synthetic egos drive at 9–24 m/s
    EXPECT_EQ(m->options.at("speed_m_s"), band);
  }
}

TEST_F(MergeCommandTest, ErrorsNameTheirCause) {
  const std::string io = absl::StrCat(" --datasets=", Path("a.tpds"), " --out=", Path("m.tpds"));
  for (const auto& [args, named] : std::vector<std::pair<std::string, std::string>>{
           {absl::StrCat("--out=", Path("m.tpds")), "--datasets"},
           {absl::StrCat("--datasets=", Path("a.tpds")), "--out"},
           {absl::StrCat("--datasets=", Path("a.tpds"), ",,", Path("b.tpds"), " --out=x"),
            "empty file name"},
           {io + " --speed=fast", "--speed"},
           {io + " --speed=20", "--speed"},
           {io + " --speed=30-10", "--speed"},
           {io + " --speed=10-10", "--speed"},
           {io + " --speed=1-2-3", "--speed"},
           {io + " --speed=nan-", "--speed"},
           {io + " " + Path("b.tpds"), "unexpected argument"},
           {io + " --subset=test", "--subset"},
       }) {
    EXPECT_EQ(Run(args), 2) << args;
    EXPECT_THAT(Slurp(dir_ / "err"), HasSubstr(named)) << args;
  }
  EXPECT_FALSE(std::filesystem::exists(Path("m.tpds")));

  // Failures name the file; nothing is written.
  EXPECT_EQ(Run(absl::StrCat("--datasets=", Path("a.tpds"), ",", Path("none.tpds"),
                             " --out=", Path("m.tpds"))),
            1);
  EXPECT_THAT(Slurp(dir_ / "err"), HasSubstr("none.tpds"));
  std::string bytes = *ReadFileBytes(Path("b.tpds"));
  bytes[bytes.size() / 2] ^= 1;
  ASSERT_TRUE(WriteFileAtomically(Path("corrupt.tpds"), bytes).ok());
  EXPECT_EQ(Run(absl::StrCat("--datasets=", Path("corrupt.tpds"), " --out=", Path("m.tpds"))), 1);
  EXPECT_THAT(Slurp(dir_ / "err"), HasSubstr("corrupt.tpds: dataset file: checksum mismatch"));
  EXPECT_EQ(Run(io + " --speed=100-"), 1);
  EXPECT_THAT(Slurp(dir_ / "err"), HasSubstr("0 pieces in the band --speed=100- m/s"));
  EXPECT_FALSE(std::filesystem::exists(Path("m.tpds")));
}

}  // namespace
}  // namespace trajpred
