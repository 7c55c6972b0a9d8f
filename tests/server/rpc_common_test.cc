// ShortenForEcho and ToGrpcStatus: how a client's text is quoted back in a status or a log line.
#include "server/rpc_common.h"

#include <string>

#include "absl/strings/str_cat.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace trajpred::server {
namespace {

using ::testing::EndsWith;
using ::testing::HasSubstr;
using ::testing::Not;
using ::testing::StartsWith;

TEST(ShortenForEchoTest, ShortTextIsKeptAsItIs) {
  EXPECT_EQ(ShortenForEcho(""), "");
  EXPECT_EQ(ShortenForEcho(std::string(64, 'a')), std::string(64, 'a'));
  EXPECT_EQ(ShortenForEcho("abc", 3), "abc");
}

TEST(ShortenForEchoTest, LongTextIsCutAndItsSizeSaid) {
  EXPECT_EQ(ShortenForEcho(std::string(65, 'a')), std::string(64, 'a') + "\u2026(65 bytes)");
  EXPECT_EQ(ShortenForEcho("abcdef", 2), "ab\u2026(6 bytes)");
  EXPECT_EQ(ShortenForEcho("abcdef", 0), "\u2026(6 bytes)");
}

TEST(ShortenForEchoTest, NoCharacterIsCutInTwo) {
  // "é" is two bytes (C3 A9), "€" three (E2 82 AC): a cut inside one backs off to its start.
  EXPECT_EQ(ShortenForEcho("a\u00e9b", 2), "a\u2026(4 bytes)");
  EXPECT_EQ(ShortenForEcho("a\u00e9b", 3), "a\u00e9\u2026(4 bytes)");
  EXPECT_EQ(ShortenForEcho("\u20ac\u20ac", 4), "\u20ac\u2026(6 bytes)");
  EXPECT_EQ(ShortenForEcho("\u20ac\u20ac", 5), "\u20ac\u2026(6 bytes)");
  EXPECT_EQ(ShortenForEcho("\u20ac\u20ac", 2), "\u2026(6 bytes)");
}

TEST(ToGrpcStatusTest, KeepsTheCodeAndAShortMessage) {
  EXPECT_TRUE(ToGrpcStatus(absl::OkStatus()).ok());
  const grpc::Status s = ToGrpcStatus(absl::NotFoundError("no model named 'x'"), "x");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(s.error_message(), "no model named 'x'");
  for (absl::StatusCode code :
       {absl::StatusCode::kInvalidArgument, absl::StatusCode::kResourceExhausted,
        absl::StatusCode::kUnavailable, absl::StatusCode::kInternal}) {
    EXPECT_EQ(static_cast<int>(ToGrpcStatus(absl::Status(code, "m")).error_code()),
              static_cast<int>(code));
  }
}

TEST(ToGrpcStatusTest, ALongClientTextIsQuotedShortened) {
  const std::string name(300, 'n');
  const grpc::Status s = ToGrpcStatus(
      absl::NotFoundError(absl::StrCat("no model named '", name, "' (serving: a)")), name);
  EXPECT_EQ(s.error_message(), absl::StrCat("no model named '", std::string(64, 'n'),
                                            "\u2026(300 bytes)' (serving: a)"));
  // A client text of at most 64 bytes is quoted whole.
  const std::string short_name(64, 's');
  EXPECT_EQ(ToGrpcStatus(absl::NotFoundError(absl::StrCat("'", short_name, "'")), short_name)
                .error_message(),
            absl::StrCat("'", short_name, "'"));
}

TEST(ToGrpcStatusTest, TheMessageNeverExceedsTheTrailerBound) {
  const std::string long_message(5000, 'm');
  const grpc::Status s = ToGrpcStatus(absl::InvalidArgumentError(long_message));
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_LE(s.error_message().size(), kMaxStatusMessageBytes);
  EXPECT_THAT(s.error_message(), StartsWith(std::string(kMaxStatusMessageBytes - 32, 'm')));
  EXPECT_THAT(s.error_message(), EndsWith("(5000 bytes)"));
  // Exactly at the bound it is kept.
  const std::string at_bound(kMaxStatusMessageBytes, 'b');
  EXPECT_EQ(ToGrpcStatus(absl::InternalError(at_bound)).error_message(), at_bound);
  // A client text that the message does not contain changes nothing.
  EXPECT_THAT(ToGrpcStatus(absl::InternalError("short"), std::string(100, 'z')).error_message(),
              Not(HasSubstr("bytes)")));
}

}  // namespace
}  // namespace trajpred::server
