#include "model/weights/safetensors.h"

#include <cstring>
#include <random>

#include "absl/strings/str_cat.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace trajpred {
namespace {

using ::testing::HasSubstr;

// A file with the given header text and data section.
std::string File(const std::string& header, const std::string& data = "") {
  std::string out(8, '\0');
  const uint64_t len = header.size();
  std::memcpy(out.data(), &len, 8);
  return out + header + data;
}

std::string Floats(std::initializer_list<float> values) {
  std::string out;
  for (float v : values) out.append(reinterpret_cast<const char*>(&v), 4);
  return out;
}

void ExpectInvalid(const std::string& bytes, const std::string& message_part) {
  absl::StatusOr<SafetensorsContents> parsed = ParseSafetensors(bytes);
  ASSERT_FALSE(parsed.ok()) << "accepted a file that should fail with: " << message_part;
  EXPECT_EQ(parsed.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(parsed.status().message(), HasSubstr(message_part));
}

TEST(SafetensorsTest, ParsesAValidFile) {
  const std::string bytes = File(
      R"({"__metadata__":{"architecture":"cnn_lstm"},"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},)"
      R"("b":{"dtype":"F32","shape":[1,1],"data_offsets":[8,12]}})",
      Floats({1.5f, -2.0f, 3.0f}));
  absl::StatusOr<SafetensorsContents> parsed = ParseSafetensors(bytes);
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  EXPECT_EQ(parsed->metadata.at("architecture"), "cnn_lstm");
  EXPECT_EQ(parsed->tensors.at("a").shape, (std::vector<int64_t>{2}));
  EXPECT_EQ(parsed->tensors.at("a").data, (std::vector<float>{1.5f, -2.0f}));
  EXPECT_EQ(parsed->tensors.at("b").data, (std::vector<float>{3.0f}));
}

TEST(SafetensorsTest, SerializeRoundTrips) {
  SafetensorsContents contents;
  contents.metadata = {{"architecture", "fc_lstm"}, {"seed", "3"}};
  contents.tensors["x.weight"] = Tensor{{2, 3}, {1, 2, 3, 4, 5, 6}};
  contents.tensors["x.bias"] = Tensor{{2}, {-1, 1}};
  const std::string bytes = SerializeSafetensors(contents);
  uint64_t header_len;
  std::memcpy(&header_len, bytes.data(), 8);
  EXPECT_EQ(header_len % 8, 0u);
  absl::StatusOr<SafetensorsContents> parsed = ParseSafetensors(bytes);
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  EXPECT_EQ(parsed->metadata, contents.metadata);
  EXPECT_EQ(parsed->tensors.at("x.weight").data, contents.tensors["x.weight"].data);
  EXPECT_EQ(parsed->tensors.at("x.bias").shape, contents.tensors["x.bias"].shape);
}

TEST(SafetensorsTest, ConvertsF64F16AndBf16) {
  const double d = 0.1;
  std::string data(reinterpret_cast<const char*>(&d), 8);
  const uint16_t half_one_and_half = 0x3e00;  // 1.5 in IEEE half
  const uint16_t bf16_minus_two = 0xc000;     // -2.0 in bfloat16
  data.append(reinterpret_cast<const char*>(&half_one_and_half), 2);
  data.append(reinterpret_cast<const char*>(&bf16_minus_two), 2);
  absl::StatusOr<SafetensorsContents> parsed =
      ParseSafetensors(File(R"({"d":{"dtype":"F64","shape":[1],"data_offsets":[0,8]},)"
                            R"("h":{"dtype":"F16","shape":[1],"data_offsets":[8,10]},)"
                            R"("b":{"dtype":"BF16","shape":[1],"data_offsets":[10,12]}})",
                            data));
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  EXPECT_FLOAT_EQ(parsed->tensors.at("d").data[0], 0.1f);
  EXPECT_FLOAT_EQ(parsed->tensors.at("h").data[0], 1.5f);
  EXPECT_FLOAT_EQ(parsed->tensors.at("b").data[0], -2.0f);
}

TEST(SafetensorsTest, RejectsAFileTooShortForAHeader) { ExpectInvalid("abc", "too short"); }

TEST(SafetensorsTest, RejectsHeaderLengthBeyondTheFile) {
  std::string bytes = File(R"({})");
  const uint64_t huge = 1000;
  std::memcpy(bytes.data(), &huge, 8);
  ExpectInvalid(bytes, "header length 1000 runs past the end");
}

TEST(SafetensorsTest, RejectsMalformedJson) {
  ExpectInvalid(File(R"({"a":{"dtype":"F32",)"), "not valid JSON");
  ExpectInvalid(File(R"([1,2])"), "not a JSON object");
}

TEST(SafetensorsTest, RejectsUnsupportedDtype) {
  ExpectInvalid(File(R"({"a":{"dtype":"I32","shape":[1],"data_offsets":[0,4]}})", Floats({1})),
                "tensor 'a' has dtype I32");
}

TEST(SafetensorsTest, RejectsOffsetsOutOfRange) {
  ExpectInvalid(File(R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]}})", Floats({1})),
                "run past the 4-byte data section");
}

TEST(SafetensorsTest, RejectsOffsetsThatEndBeforeTheyBegin) {
  ExpectInvalid(File(R"({"a":{"dtype":"F32","shape":[0],"data_offsets":[4,0]}})", Floats({1})),
                "end before they begin");
}

TEST(SafetensorsTest, RejectsOverlappingTensors) {
  ExpectInvalid(File(R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},)"
                     R"("b":{"dtype":"F32","shape":[2],"data_offsets":[4,12]}})",
                     Floats({1, 2, 3})),
                "overlap");
}

TEST(SafetensorsTest, RejectsBytesThatBelongToNoTensor) {
  ExpectInvalid(File(R"({"a":{"dtype":"F32","shape":[1],"data_offsets":[4,8]}})", Floats({1, 2})),
                "bytes 0–4 of the data section belong to no tensor");
  ExpectInvalid(File(R"({"a":{"dtype":"F32","shape":[1],"data_offsets":[0,4]}})", Floats({1, 2})),
                "bytes 4–8 of the data section belong to no tensor");
}

TEST(SafetensorsTest, RejectsShapeThatDisagreesWithTheBytes) {
  ExpectInvalid(File(R"({"a":{"dtype":"F32","shape":[3],"data_offsets":[0,8]}})", Floats({1, 2})),
                "has 8 bytes of data but its shape and dtype need 12");
}

TEST(SafetensorsTest, RejectsMalformedEntries) {
  ExpectInvalid(File(R"({"a":{"shape":[1],"data_offsets":[0,4]}})", Floats({1})), "no dtype");
  ExpectInvalid(File(R"({"a":{"dtype":"F32","shape":[-1],"data_offsets":[0,4]}})", Floats({1})),
                "invalid dimension -1");
  ExpectInvalid(File(R"({"a":{"dtype":"F32","shape":[1],"data_offsets":[0]}})", Floats({1})),
                "no data_offsets");
  ExpectInvalid(
      File(R"({"a":{"dtype":"F32","shape":[1099511627776,1099511627776],"data_offsets":[0,4]}})",
           Floats({1})),
      "tensor 'a'");
  ExpectInvalid(File(R"({"a":7})"), "not an object");
  ExpectInvalid(File(R"({"__metadata__":{"k":1}})"), "__metadata__ value 'k' is not a string");
}

// A long dimension string was dumped into the message whole.
TEST(SafetensorsTest, NamesALongDimensionShortened) {
  const std::string long_string = "\"" + std::string(100'000, 'x') + "\"";
  absl::StatusOr<SafetensorsContents> parsed = ParseSafetensors(
      File(R"({"a":{"dtype":"F32","shape":[)" + long_string + R"(],"data_offsets":[0,4]}})",
           Floats({1})));
  ASSERT_FALSE(parsed.ok());
  EXPECT_THAT(parsed.status().message(), HasSubstr("tensor 'a' has an invalid dimension"));
  EXPECT_LT(parsed.status().message().size(), 200u);
}

// A tree of a header of nested '[' cost about 77 times its size (3 GB for 40 MB): nesting
// deeper than the format's is refused by a pass that builds nothing, wherever it is.
TEST(SafetensorsTest, RefusesNestingDeeperThanAHeaders) {
  const std::string deep = std::string(100'000, '[') + std::string(100'000, ']');
  ExpectInvalid(File(deep), "header nests deeper than 3 levels");
  ExpectInvalid(
      File(R"({"a":{"dtype":"F32","shape":[)" + deep + R"(],"data_offsets":[0,4]}})", Floats({1})),
      "header nests deeper than 3 levels");
  ExpectInvalid(File(R"({"__metadata__":{"k":{"deeper":[1]}}})"), "nests deeper than 3 levels");
  // Only the first levels are ever looked at: an unclosed nesting is refused just the same.
  ExpectInvalid(File(std::string(100'000, '[')), "header nests deeper than 3 levels");
}

TEST(SafetensorsTest, RefusesAHeaderOverTheBoundBeforeParsingIt) {
  const std::string padding(kMaxSafetensorsHeaderBytes - 2, ' ');
  absl::StatusOr<SafetensorsContents> at = ParseSafetensors(File("{" + padding + "}"));
  ASSERT_TRUE(at.ok()) << at.status();
  ExpectInvalid(File("{ " + padding + "}"),
                absl::StrCat("header length ", kMaxSafetensorsHeaderBytes + 1,
                             " exceeds the limit of ", kMaxSafetensorsHeaderBytes, " bytes"));
  // A file that needs more (a training checkpoint's history) says so.
  EXPECT_TRUE(ParseSafetensors(File("{ " + padding + "}"), {.max_header_bytes = 2 << 20}).ok());
}

TEST(SafetensorsTest, RefusesMoreValuesThanTheBound) {
  std::string many = R"({"__metadata__":{)";
  for (size_t i = 0; i < kMaxSafetensorsHeaderValues; ++i) {
    absl::StrAppend(&many, i ? "," : "", "\"", i, "\":\"\"");
  }
  ExpectInvalid(File(many + "}}"),
                absl::StrCat("more than ", kMaxSafetensorsHeaderValues, " JSON values"));
  EXPECT_TRUE(ParseSafetensors(File(many + "}}"), {.max_header_values = 1 << 17}).ok());
}

// Property: no truncation or corruption of a valid file crashes the parser or reads out of
// bounds (run under ASan in CI); each either parses or returns InvalidArgument.
TEST(SafetensorsTest, TruncationsAndCorruptionsNeverCrash) {
  SafetensorsContents contents;
  contents.metadata = {{"architecture", "cnn_lstm"}};
  contents.tensors["w"] = Tensor{{3, 4}, std::vector<float>(12, 0.5f)};
  contents.tensors["v"] = Tensor{{5}, std::vector<float>(5, -1.0f)};
  const std::string valid = SerializeSafetensors(contents);
  for (size_t len = 0; len < valid.size(); ++len) {
    absl::StatusOr<SafetensorsContents> parsed = ParseSafetensors(valid.substr(0, len));
    EXPECT_FALSE(parsed.ok()) << "truncated to " << len << " bytes";
  }
  std::mt19937 rng(42);
  for (int trial = 0; trial < 3000; ++trial) {
    std::string corrupt = valid;
    const int flips = 1 + static_cast<int>(rng() % 4);
    for (int f = 0; f < flips; ++f) corrupt[rng() % corrupt.size()] = static_cast<char>(rng());
    absl::StatusOr<SafetensorsContents> parsed = ParseSafetensors(corrupt);
    if (!parsed.ok()) {
      EXPECT_EQ(parsed.status().code(), absl::StatusCode::kInvalidArgument);
    }
  }
}

}  // namespace
}  // namespace trajpred
