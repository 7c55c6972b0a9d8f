#include "util/gzip.h"

#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/util/gzip_testing.h"

namespace trajpred {
namespace {

using ::testing::HasSubstr;

// Text that compresses well but not to nothing: lines of numbers, as trajectory files hold.
std::string Text(size_t bytes) {
  std::mt19937_64 rng(5);
  std::string out;
  while (out.size() < bytes) absl::StrAppend(&out, rng() % 100'000, ",", rng() % 1000, "\n");
  out.resize(bytes);
  return out;
}

// Feeds `gz` in pieces of `feed` bytes; returns the output, or the first error.
absl::StatusOr<std::string> Inflate(const std::string& gz, size_t feed, int64_t limit,
                                    size_t* largest_piece = nullptr) {
  GzipInflater inflater("in.gz", limit);
  std::string out;
  for (size_t at = 0; at < gz.size(); at += feed) {
    absl::Status s =
        inflater.Feed(absl::string_view(gz).substr(at, feed), [&](absl::string_view p) {
          if (largest_piece != nullptr) *largest_piece = std::max(*largest_piece, p.size());
          out.append(p.data(), p.size());
          return absl::OkStatus();
        });
    if (!s.ok()) return s;
  }
  if (absl::Status s = inflater.Finish(); !s.ok()) return s;
  return out;
}

TEST(GzipTest, RecognisesTheMagic) {
  EXPECT_TRUE(IsGzip(testing::Gzip("x")));
  EXPECT_FALSE(IsGzip("Vehicle_ID,Frame_ID"));
  EXPECT_FALSE(IsGzip("\x1f"));
  EXPECT_FALSE(IsGzip(""));
}

TEST(GzipTest, StreamsInAnyFeedSizeAndPiecesOfAtMost64KiB) {
  const std::string text = Text(700'000);
  const std::string gz = testing::Gzip(text);
  for (size_t feed : {size_t{1}, size_t{7}, size_t{4096}, gz.size()}) {
    size_t largest = 0;
    absl::StatusOr<std::string> out = Inflate(gz, feed, 1 << 30, &largest);
    ASSERT_TRUE(out.ok()) << feed << ": " << out.status();
    EXPECT_EQ(*out, text) << feed;
    EXPECT_LE(largest, GzipInflater::kPieceBytes);
    EXPECT_GT(largest, 0u);
  }
  // Far more output than input (5 MB of zeros, fed in 1 MiB pieces): none is left inside zlib.
  const std::string zeros(5'000'000, '\0');
  absl::StatusOr<std::string> out = Inflate(testing::Gzip(zeros), 1 << 20, 1 << 30);
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_EQ(*out, zeros);
}

TEST(GzipTest, JoinedMembersAreOneStream) {
  const std::string a = Text(10'000), b = Text(3'000), empty;
  const std::string gz = testing::Gzip(a) + testing::Gzip(empty) + testing::Gzip(b);
  for (size_t feed : {size_t{1}, size_t{100}, gz.size()}) {
    absl::StatusOr<std::string> out = Inflate(gz, feed, 1 << 20);
    ASSERT_TRUE(out.ok()) << out.status();
    EXPECT_EQ(*out, a + b);
  }
  absl::StatusOr<std::string> whole = Gunzip("in.gz", gz, 1 << 20);
  ASSERT_TRUE(whole.ok()) << whole.status();
  EXPECT_EQ(*whole, a + b);
}

TEST(GzipTest, TruncatedDataIsAnErrorNamingTheInput) {
  const std::string gz = testing::Gzip(Text(20'000));
  for (size_t cut : {size_t{0}, size_t{1}, size_t{10}, gz.size() / 2, gz.size() - 1}) {
    absl::StatusOr<std::string> out = Gunzip("in.gz", gz.substr(0, cut), 1 << 20);
    ASSERT_FALSE(out.ok()) << cut;
    EXPECT_TRUE(absl::IsInvalidArgument(out.status())) << out.status();
    EXPECT_THAT(out.status().message(), HasSubstr("in.gz: gzip data is truncated")) << cut;
    EXPECT_THAT(Inflate(gz.substr(0, cut), 3, 1 << 20).status().message(),
                HasSubstr("in.gz: gzip data is truncated"));
  }
}

TEST(GzipTest, CorruptDataAndTrailingBytesAreErrors) {
  const std::string text = Text(20'000);
  std::string bad = testing::Gzip(text);
  bad[bad.size() / 2] ^= 0x55;
  bad[bad.size() / 2 + 1] ^= 0x55;
  absl::StatusOr<std::string> out = Gunzip("in.gz", bad, 1 << 20);
  ASSERT_FALSE(out.ok());
  EXPECT_TRUE(absl::IsInvalidArgument(out.status())) << out.status();
  EXPECT_THAT(out.status().message(), HasSubstr("in.gz: corrupt gzip data ("));

  // The trailer's checksum is checked.
  std::string wrong_crc = testing::Gzip(text);
  wrong_crc[wrong_crc.size() - 6] ^= 1;
  EXPECT_THAT(Gunzip("in.gz", wrong_crc, 1 << 20).status().message(),
              HasSubstr("corrupt gzip data"));
  // Bytes after the last member that are not another member.
  EXPECT_THAT(Gunzip("in.gz", testing::Gzip(text) + "garbage!", 1 << 20).status().message(),
              HasSubstr("corrupt gzip data"));
  EXPECT_THAT(Inflate(testing::Gzip(text) + "garbage!", 5, 1 << 20).status().message(),
              HasSubstr("corrupt gzip data"));
}

TEST(GzipTest, OutputBeyondTheLimitIsRefusedNamingInputAndLimit) {
  const std::string text = Text(300'000);
  const std::string gz = testing::Gzip(text);
  absl::StatusOr<std::string> exact = Gunzip("in.gz", gz, static_cast<int64_t>(text.size()));
  ASSERT_TRUE(exact.ok()) << exact.status();
  EXPECT_EQ(*exact, text);
  const int64_t limit = static_cast<int64_t>(text.size()) - 1;
  absl::StatusOr<std::string> over = Gunzip("in.gz", gz, limit);
  ASSERT_FALSE(over.ok());
  EXPECT_TRUE(absl::IsResourceExhausted(over.status())) << over.status();
  EXPECT_THAT(over.status().message(),
              HasSubstr(absl::StrCat("in.gz: gzip data inflates to more than the limit of ", limit,
                                     " bytes")));
  // Streaming, the sink never receives more than the limit.
  GzipInflater inflater("in.gz", 100'000);
  size_t received = 0;
  absl::Status s = inflater.Feed(gz, [&](absl::string_view p) {
    received += p.size();
    return absl::OkStatus();
  });
  EXPECT_TRUE(absl::IsResourceExhausted(s)) << s;
  EXPECT_LE(received, 100'000u);
  EXPECT_TRUE(absl::IsResourceExhausted(inflater.Finish()));
  EXPECT_TRUE(absl::IsResourceExhausted(Gunzip("in.gz", gz, -5).status()));
}

TEST(GzipTest, TheSinksErrorStopsInflationAndStays) {
  const std::string gz = testing::Gzip(Text(300'000));
  GzipInflater inflater("in.gz", 1 << 20);
  int calls = 0;
  auto sink = [&](absl::string_view) {
    ++calls;
    return absl::DataLossError("the parse failed");
  };
  EXPECT_TRUE(absl::IsDataLoss(inflater.Feed(absl::string_view(gz).substr(0, 1000), sink)));
  EXPECT_EQ(calls, 1);
  EXPECT_TRUE(absl::IsDataLoss(inflater.Feed(absl::string_view(gz).substr(1000), sink)));
  EXPECT_EQ(calls, 1);
  EXPECT_TRUE(absl::IsDataLoss(inflater.Finish()));
}

TEST(GzipTest, RandomMutationsNeverCrash) {
  const std::string gz = testing::Gzip(Text(5'000)) + testing::Gzip(Text(2'000));
  std::mt19937_64 rng(11);
  for (int trial = 0; trial < 2000; ++trial) {
    std::string bad = gz;
    for (int k = 0; k < 1 + trial % 4; ++k) bad[rng() % bad.size()] = static_cast<char>(rng());
    absl::StatusOr<std::string> out = Gunzip("in.gz", bad, 8'000);
    if (out.ok()) {
      EXPECT_LE(out->size(), 8'000u);
    }
  }
}

}  // namespace
}  // namespace trajpred
