#include "model/dataset/dataset_file.h"

#include <bit>
#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "model/weights/safetensors.h"
#include "model/weights/sha256.h"
#include "util/file_io.h"

namespace trajpred {
namespace {

static_assert(std::endian::native == std::endian::little,
              "the dataset file is little-endian and read by memcpy");

constexpr char kMagic[8] = {'T', 'R', 'A', 'J', 'P', 'D', 'S', '\n'};
constexpr size_t kPrefixBytes = 8 + 4 + 4 + 8;
// A piece record: 6 ints, the 9 slot ids, and from version 2 the slot mask and the ego's lane.
constexpr int kPieceIntsV1 = 6 + kSlots;
constexpr int kPieceInts = kPieceIntsV1 + 2;
constexpr uint32_t kOldestVersion = 1;
constexpr size_t kMaxHeaderBytes = 64 << 20;
constexpr size_t kChecksumBytes = 64;

absl::Status Invalid(absl::string_view what) {
  return absl::DataLossError(absl::StrCat("dataset file: ", what));
}

template <typename T>
void Append(std::string& out, const T& value) {
  out.append(reinterpret_cast<const char*>(&value), sizeof(T));
}

template <typename T>
T Load(const char* p) {
  T value;
  std::memcpy(&value, p, sizeof(T));
  return value;
}

// Empty when `p`'s slot mask fits its record: the ego's bit set, no bit beyond the nine slots,
// and every slot where no vehicle was found empty.
std::string SlotMaskProblem(const PieceInfo& p) {
  if ((p.slots & ~kAllSlots) != 0 || !SlotPresent(p.slots, kEgoSlot)) {
    return absl::StrCat("slot mask 0x", absl::Hex(p.slots),
                        " lacks the ego's slot or has a bit beyond the nine slots");
  }
  for (int s = 0; s < kSlots; ++s) {
    if (p.neighbour_ids[s] == kNoNeighbourId && SlotPresent(p.slots, s)) {
      return absl::StrCat("slot ", s + 1, " has no vehicle but is present in slot mask 0x",
                          absl::Hex(p.slots));
    }
  }
  return "";
}

// The index of the first non-finite float, or -1.
int64_t FirstNonFinite(const std::vector<float>& values) {
  for (size_t i = 0; i < values.size(); ++i) {
    if (!std::isfinite(values[i])) return static_cast<int64_t>(i);
  }
  return -1;
}

absl::Status CheckConsistent(const Dataset& d) {
  const size_t n = d.pieces.size();
  if (d.scenes.size() != n * kSceneFloats) {
    return absl::InvalidArgumentError(
        absl::StrCat("dataset has ", n, " pieces but ", d.scenes.size(), " scene floats"));
  }
  if (d.futures.size() != n * kFutureFloats) {
    return absl::InvalidArgumentError(
        absl::StrCat("dataset has ", n, " pieces but ", d.futures.size(), " future floats"));
  }
  for (size_t i = 0; i < n; ++i) {
    if (d.pieces[i].source >= d.sources.size()) {
      return absl::InvalidArgumentError(absl::StrCat("piece ", i, " names source ",
                                                     d.pieces[i].source, " of ", d.sources.size()));
    }
    if (const std::string problem = SlotMaskProblem(d.pieces[i]); !problem.empty()) {
      return absl::InvalidArgumentError(absl::StrCat("piece ", i, ": ", problem));
    }
  }
  if (int64_t bad = FirstNonFinite(d.scenes); bad >= 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("piece ", bad / kSceneFloats, " has a non-finite scene value"));
  }
  if (int64_t bad = FirstNonFinite(d.futures); bad >= 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("piece ", bad / kFutureFloats, " has a non-finite future value"));
  }
  return absl::OkStatus();
}

// The body: piece records of `piece_ints` ints (kPieceIntsV1 or kPieceInts), scenes, futures.
std::string SerializeBody(const Dataset& d, int piece_ints) {
  std::string body;
  body.reserve(d.size() *
               (piece_ints * sizeof(int32_t) + (kSceneFloats + kFutureFloats) * sizeof(float)));
  for (const PieceInfo& p : d.pieces) {
    const int32_t ints[6] = {
        static_cast<int32_t>(p.source), p.period, p.vehicle_id, p.frame, p.lane_change_frame,
        static_cast<int32_t>(p.split)};
    for (int32_t v : ints) Append(body, v);
    for (int32_t id : p.neighbour_ids) Append(body, id);
    if (piece_ints == kPieceInts) {
      Append(body, static_cast<int32_t>(p.slots));
      Append(body, p.lane);
    }
  }
  body.append(reinterpret_cast<const char*>(d.scenes.data()), d.scenes.size() * sizeof(float));
  body.append(reinterpret_cast<const char*>(d.futures.data()), d.futures.size() * sizeof(float));
  return body;
}

}  // namespace

std::string SerializePieces(const Dataset& d) {
  std::string bytes = SerializeBody(d, kPieceIntsV1);
  const std::vector<SlotMask> masks = SlotMasksOf(d);
  if (!masks.empty()) {
    bytes.append(reinterpret_cast<const char*>(masks.data()), masks.size() * sizeof(SlotMask));
  }
  return bytes;
}

absl::StatusOr<std::string> SerializeDataset(const Dataset& d) {
  if (absl::Status s = CheckConsistent(d); !s.ok()) return s;
  const size_t n = d.pieces.size();
  size_t train = 0;
  for (const PieceInfo& p : d.pieces) train += p.split == Split::kTrain;
  const std::string body = SerializeBody(d, kPieceInts);

  nlohmann::json header;
  header["format"] = "trajpred-dataset";
  header["version"] = kDatasetFileVersion;
  header["pieces"] = n;
  header["train"] = train;
  header["test"] = n - train;
  header["scene_floats"] = kSceneFloats;
  header["future_floats"] = kFutureFloats;
  header["units"] = "ft";
  header["sources"] = nlohmann::json::array();
  for (const DatasetSource& s : d.sources) {
    header["sources"].push_back({{"path", s.path}, {"sha256", s.sha256}});
  }
  header["options"] = d.options;
  header["pieces_sha256"] = Sha256Hex(SerializePieces(d));
  const std::string header_text = header.dump();

  std::string out;
  out.reserve(kPrefixBytes + header_text.size() + body.size());
  out.append(kMagic, sizeof(kMagic));
  Append(out, kDatasetFileVersion);
  Append(out, uint32_t{0});
  Append(out, static_cast<uint64_t>(header_text.size()));
  out += header_text;
  out += body;
  out += Sha256Hex(out);
  return out;
}

absl::StatusOr<Dataset> ParseDataset(absl::string_view file) {
  if (file.size() < kPrefixBytes + kChecksumBytes) {
    return Invalid(absl::StrCat("only ", file.size(), " bytes, shorter than the fixed parts"));
  }
  if (std::memcmp(file.data(), kMagic, sizeof(kMagic)) != 0) {
    return Invalid("not a trajpred dataset (bad magic)");
  }
  // Everything but the trailing checksum.
  const absl::string_view bytes = file.substr(0, file.size() - kChecksumBytes);
  const uint32_t version = Load<uint32_t>(bytes.data() + 8);
  if (version < kOldestVersion || version > kDatasetFileVersion) {
    return Invalid(absl::StrCat("version ", version, ", this build reads versions ", kOldestVersion,
                                " to ", kDatasetFileVersion));
  }
  const int piece_ints = version == 1 ? kPieceIntsV1 : kPieceInts;
  const size_t piece_bytes = piece_ints * sizeof(int32_t);
  const uint64_t header_len = Load<uint64_t>(bytes.data() + 16);
  if (header_len > kMaxHeaderBytes || header_len > bytes.size() - kPrefixBytes) {
    return Invalid(
        absl::StrCat("header length ", header_len, " exceeds the file (", bytes.size(), " bytes)"));
  }
  const nlohmann::json header = nlohmann::json::parse(bytes.substr(kPrefixBytes, header_len),
                                                      nullptr, /*allow_exceptions=*/false);
  if (header.is_discarded() || !header.is_object()) return Invalid("header is not a JSON object");

  auto get_count = [&](const char* key) -> absl::StatusOr<uint64_t> {
    auto it = header.find(key);
    if (it == header.end() || !it->is_number_unsigned()) {
      return Invalid(absl::StrCat("header field '", key, "' missing or not a count"));
    }
    return it->get<uint64_t>();
  };
  absl::StatusOr<uint64_t> n = get_count("pieces");
  absl::StatusOr<uint64_t> train = get_count("train");
  absl::StatusOr<uint64_t> test = get_count("test");
  absl::StatusOr<uint64_t> scene_floats = get_count("scene_floats");
  absl::StatusOr<uint64_t> future_floats = get_count("future_floats");
  for (const auto* s : {&n, &train, &test, &scene_floats, &future_floats}) {
    if (!s->ok()) return s->status();
  }
  if (*scene_floats != kSceneFloats || *future_floats != kFutureFloats) {
    return Invalid(absl::StrCat("tensor sizes ", *scene_floats, "/", *future_floats, ", expected ",
                                kSceneFloats, "/", kFutureFloats));
  }
  if (*train + *test != *n) {
    return Invalid(absl::StrCat("train ", *train, " + test ", *test, " != pieces ", *n));
  }
  const size_t per_piece = piece_bytes + (kSceneFloats + kFutureFloats) * sizeof(float);
  const absl::string_view body = bytes.substr(kPrefixBytes + header_len);
  if (*n > body.size() / per_piece || body.size() != *n * per_piece) {
    return Invalid(absl::StrCat("body is ", body.size(), " bytes, ", *n, " pieces need ",
                                *n * per_piece, " (truncated or padded file)"));
  }
  if (file.substr(bytes.size()) != Sha256Hex(bytes)) {
    return Invalid("checksum mismatch (corrupt file)");
  }

  Dataset d;
  auto sources = header.find("sources");
  if (sources == header.end() || !sources->is_array()) return Invalid("header has no sources");
  for (const nlohmann::json& s : *sources) {
    if (!s.is_object() || !s.contains("path") || !s["path"].is_string() || !s.contains("sha256") ||
        !s["sha256"].is_string()) {
      return Invalid("a source is not {path, sha256}");
    }
    d.sources.push_back({s["path"].get<std::string>(), s["sha256"].get<std::string>()});
  }
  auto options = header.find("options");
  if (options == header.end() || !options->is_object()) return Invalid("header has no options");
  for (const auto& [key, value] : options->items()) {
    if (!value.is_string()) return Invalid(absl::StrCat("option '", key, "' is not a string"));
    d.options[key] = value.get<std::string>();
  }

  d.pieces.resize(*n);
  const char* p = body.data();
  uint64_t train_seen = 0;
  for (uint64_t i = 0; i < *n; ++i, p += piece_bytes) {
    int32_t ints[kPieceInts];
    std::memcpy(ints, p, piece_bytes);
    PieceInfo& info = d.pieces[i];
    if (ints[0] < 0 || static_cast<size_t>(ints[0]) >= d.sources.size()) {
      return Invalid(
          absl::StrCat("piece ", i, " names source ", ints[0], " of ", d.sources.size()));
    }
    if (ints[5] != 0 && ints[5] != 1) {
      return Invalid(absl::StrCat("piece ", i, " has split ", ints[5]));
    }
    info.source = static_cast<uint32_t>(ints[0]);
    info.period = ints[1];
    info.vehicle_id = ints[2];
    info.frame = ints[3];
    info.lane_change_frame = ints[4];
    info.split = ints[5] == 0 ? Split::kTrain : Split::kTest;
    train_seen += ints[5] == 0;
    std::memcpy(info.neighbour_ids, ints + 6, sizeof(info.neighbour_ids));
    if (piece_ints == kPieceInts) {  // version 1 knew complete scenes alone, and no lanes
      const int32_t mask = ints[kPieceIntsV1];
      if (mask < 0 || mask > kAllSlots) {
        return Invalid(absl::StrCat("piece ", i, " has slot mask ", mask));
      }
      info.slots = static_cast<SlotMask>(mask);
      info.lane = ints[kPieceIntsV1 + 1];
    }
    // Version 1's pieces are complete scenes: a slot without a vehicle is as wrong there as a
    // mask that does not fit in version 2, and the writer refuses both.
    if (const std::string problem = SlotMaskProblem(info); !problem.empty()) {
      return Invalid(absl::StrCat("piece ", i, ": ", problem));
    }
  }
  if (train_seen != *train) {
    return Invalid(
        absl::StrCat("header says ", *train, " train pieces, the table has ", train_seen));
  }
  d.scenes.resize(*n * kSceneFloats);
  d.futures.resize(*n * kFutureFloats);
  if (*n > 0) {  // memcpy from or to the null data() of an empty vector is undefined
    std::memcpy(d.scenes.data(), p, d.scenes.size() * sizeof(float));
    p += d.scenes.size() * sizeof(float);
    std::memcpy(d.futures.data(), p, d.futures.size() * sizeof(float));
  }
  if (int64_t bad = FirstNonFinite(d.scenes); bad >= 0) {
    return Invalid(absl::StrCat("piece ", bad / kSceneFloats, " has a non-finite scene value"));
  }
  if (int64_t bad = FirstNonFinite(d.futures); bad >= 0) {
    return Invalid(absl::StrCat("piece ", bad / kFutureFloats, " has a non-finite future value"));
  }
  // Files written before the pieces' SHA-256 was recorded lack it; the checksum covers them.
  if (auto recorded = header.find("pieces_sha256"); recorded != header.end()) {
    if (!recorded->is_string() || recorded->get<std::string>() != Sha256Hex(SerializePieces(d))) {
      return Invalid("header field 'pieces_sha256' does not match the pieces");
    }
  }
  return d;
}

absl::Status WriteDatasetFile(const std::string& path, const Dataset& dataset) {
  absl::StatusOr<std::string> bytes = SerializeDataset(dataset);
  if (!bytes.ok()) return bytes.status();
  return WriteFileAtomically(path, *bytes);
}

absl::StatusOr<Dataset> ReadDatasetFile(const std::string& path) {
  absl::StatusOr<std::string> bytes = ReadFileBytes(path);
  if (!bytes.ok()) return bytes.status();
  absl::StatusOr<Dataset> d = ParseDataset(*bytes);
  if (!d.ok())
    return absl::Status(d.status().code(), absl::StrCat(path, ": ", d.status().message()));
  return d;
}

}  // namespace trajpred
