#include "model/weights/safetensors.h"

#include <algorithm>
#include <bit>
#include <cstdint>
#include <cstring>
#include <limits>
#include <nlohmann/json.hpp>
#include <vector>

#include "absl/strings/str_cat.h"

namespace trajpred {
namespace {

static_assert(std::endian::native == std::endian::little,
              "safetensors data is little-endian; this build assumes a little-endian host");

uint64_t ReadLittleEndian64(const char* p) {
  uint64_t v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

float HalfToFloat(uint16_t h) {
  const uint32_t sign = static_cast<uint32_t>(h & 0x8000u) << 16;
  const uint32_t exponent = (h >> 10) & 0x1f;
  uint32_t mantissa = h & 0x3ffu;
  uint32_t bits;
  if (exponent == 0) {
    if (mantissa == 0) {
      bits = sign;
    } else {  // subnormal: normalise
      int e = -1;
      do {
        ++e;
        mantissa <<= 1;
      } while ((mantissa & 0x400u) == 0);
      bits = sign | static_cast<uint32_t>(127 - 15 - e) << 23 | (mantissa & 0x3ffu) << 13;
    }
  } else if (exponent == 0x1f) {
    bits = sign | 0x7f800000u | mantissa << 13;
  } else {
    bits = sign | (exponent + 127 - 15) << 23 | mantissa << 13;
  }
  return std::bit_cast<float>(bits);
}

struct DtypeInfo {
  absl::string_view name;
  size_t bytes;
};
constexpr DtypeInfo kDtypes[] = {{"F32", 4}, {"F64", 8}, {"F16", 2}, {"BF16", 2}};

float DecodeElement(absl::string_view dtype, const char* p) {
  if (dtype == "F32") {
    float v;
    std::memcpy(&v, p, 4);
    return v;
  }
  if (dtype == "F64") {
    double v;
    std::memcpy(&v, p, 8);
    return static_cast<float>(v);
  }
  uint16_t half;
  std::memcpy(&half, p, 2);
  if (dtype == "F16") return HalfToFloat(half);
  return std::bit_cast<float>(static_cast<uint32_t>(half) << 16);  // BF16
}

struct Entry {
  std::string name;
  std::string dtype;
  size_t element_bytes;
  std::vector<int64_t> shape;
  uint64_t begin;
  uint64_t end;
};

absl::Status Invalid(absl::string_view what) {
  return absl::InvalidArgumentError(absl::StrCat("safetensors: ", what));
}

// A first pass over the header that keeps nothing: it stops at the first container nested deeper
// than a header's, or the first value past the count bound, before the tree is built (the tree of
// a 40 MB header of nested '[' took 1.5 GB).
class HeaderShapeCheck : public nlohmann::json_sax<nlohmann::json> {
 public:
  explicit HeaderShapeCheck(size_t max_values) : max_values_(max_values) {}
  absl::Status status() const { return status_; }

  bool null() override { return Value(); }
  bool boolean(bool) override { return Value(); }
  bool number_integer(number_integer_t) override { return Value(); }
  bool number_unsigned(number_unsigned_t) override { return Value(); }
  bool number_float(number_float_t, const string_t&) override { return Value(); }
  bool string(string_t&) override { return Value(); }
  bool binary(binary_t&) override { return Value(); }
  bool start_object(std::size_t) override { return Open(); }
  bool start_array(std::size_t) override { return Open(); }
  bool key(string_t&) override { return true; }
  bool end_object() override { return Close(); }
  bool end_array() override { return Close(); }
  bool parse_error(std::size_t position, const std::string&,
                   const nlohmann::detail::exception&) override {
    status_ = Invalid(absl::StrCat("header is not valid JSON (at byte ", position, ")"));
    return false;
  }

 private:
  bool Value() {
    if (++values_ <= max_values_) return true;
    status_ = Invalid(absl::StrCat("header has more than ", max_values_,
                                   " JSON values (a real one has about 10 per tensor)"));
    return false;
  }
  bool Open() {
    if (++depth_ <= kMaxSafetensorsHeaderDepth) return Value();
    status_ = Invalid(absl::StrCat("header nests deeper than ", kMaxSafetensorsHeaderDepth,
                                   " levels (the header object, a tensor's object, its shape "
                                   "and data_offsets arrays)"));
    return false;
  }
  bool Close() {
    --depth_;
    return true;
  }

  const size_t max_values_;
  int depth_ = 0;
  size_t values_ = 0;
  absl::Status status_;
};

absl::StatusOr<Entry> ParseEntry(const std::string& name, const nlohmann::json& value) {
  Entry entry;
  entry.name = name;
  if (!value.is_object()) return Invalid(absl::StrCat("tensor '", name, "' is not an object"));
  auto dtype = value.find("dtype");
  if (dtype == value.end() || !dtype->is_string()) {
    return Invalid(absl::StrCat("tensor '", name, "' has no dtype string"));
  }
  entry.dtype = dtype->get<std::string>();
  entry.element_bytes = 0;
  for (const DtypeInfo& info : kDtypes) {
    if (info.name == entry.dtype) entry.element_bytes = info.bytes;
  }
  if (entry.element_bytes == 0) {
    return Invalid(absl::StrCat("tensor '", name, "' has dtype ", entry.dtype,
                                "; supported: F32 (and F64, F16, BF16, converted to F32)"));
  }
  auto shape = value.find("shape");
  if (shape == value.end() || !shape->is_array()) {
    return Invalid(absl::StrCat("tensor '", name, "' has no shape array"));
  }
  uint64_t elements = 1;
  for (const nlohmann::json& dim : *shape) {
    if (!dim.is_number_unsigned() || dim.get<uint64_t>() > (uint64_t{1} << 40)) {
      // A dimension is a scalar (HeaderShapeCheck refuses anything nested deeper); a long
      // string would flood the message.
      std::string shown = dim.dump();
      if (shown.size() > 40) shown = absl::StrCat(shown.substr(0, 40), "...");
      return Invalid(absl::StrCat("tensor '", name, "' has an invalid dimension ", shown));
    }
    const uint64_t d = dim.get<uint64_t>();
    if (d != 0 && elements > (uint64_t{1} << 40) / d) {
      return Invalid(absl::StrCat("tensor '", name, "' has too many elements"));
    }
    elements *= d;
    entry.shape.push_back(static_cast<int64_t>(d));
  }
  auto offsets = value.find("data_offsets");
  if (offsets == value.end() || !offsets->is_array() || offsets->size() != 2 ||
      !(*offsets)[0].is_number_unsigned() || !(*offsets)[1].is_number_unsigned()) {
    return Invalid(absl::StrCat("tensor '", name, "' has no data_offsets [begin, end]"));
  }
  entry.begin = (*offsets)[0].get<uint64_t>();
  entry.end = (*offsets)[1].get<uint64_t>();
  if (entry.end < entry.begin) {
    return Invalid(absl::StrCat("tensor '", name, "' has data_offsets [", entry.begin, ", ",
                                entry.end, "] that end before they begin"));
  }
  if (entry.end - entry.begin != elements * entry.element_bytes) {
    return Invalid(absl::StrCat("tensor '", name, "' has ", entry.end - entry.begin,
                                " bytes of data but its shape and dtype need ",
                                elements * entry.element_bytes));
  }
  return entry;
}

}  // namespace

absl::StatusOr<SafetensorsContents> ParseSafetensors(absl::string_view bytes,
                                                     const SafetensorsLimits& limits) {
  if (bytes.size() < 8) {
    return Invalid(absl::StrCat("file is ", bytes.size(), " bytes, too short for a header"));
  }
  const uint64_t header_len = ReadLittleEndian64(bytes.data());
  if (header_len > bytes.size() - 8) {
    return Invalid(absl::StrCat("header length ", header_len, " runs past the end of the ",
                                bytes.size(), "-byte file"));
  }
  if (header_len > limits.max_header_bytes) {
    return Invalid(absl::StrCat("header length ", header_len, " exceeds the limit of ",
                                limits.max_header_bytes, " bytes"));
  }
  const std::string_view header(bytes.data() + 8, header_len);
  const absl::string_view data = bytes.substr(8 + header_len);
  HeaderShapeCheck check(limits.max_header_values);
  if (!nlohmann::json::sax_parse(header, &check)) {
    return check.status().ok() ? Invalid("header is not valid JSON") : check.status();
  }
  nlohmann::json json = nlohmann::json::parse(header, nullptr, /*allow_exceptions=*/false);
  if (json.is_discarded()) return Invalid("header is not valid JSON");
  if (!json.is_object()) return Invalid("header is not a JSON object");

  SafetensorsContents contents;
  std::vector<Entry> entries;
  for (auto it = json.begin(); it != json.end(); ++it) {
    if (it.key() == "__metadata__") {
      if (!it->is_object()) return Invalid("__metadata__ is not an object");
      for (auto m = it->begin(); m != it->end(); ++m) {
        if (!m->is_string()) {
          return Invalid(absl::StrCat("__metadata__ value '", m.key(), "' is not a string"));
        }
        contents.metadata[m.key()] = m->get<std::string>();
      }
      continue;
    }
    absl::StatusOr<Entry> entry = ParseEntry(it.key(), *it);
    if (!entry.ok()) return entry.status();
    if (entry->end > data.size()) {
      return Invalid(absl::StrCat("tensor '", entry->name, "' data_offsets [", entry->begin, ", ",
                                  entry->end, "] run past the ", data.size(),
                                  "-byte data section"));
    }
    entries.push_back(*std::move(entry));
  }

  // The data must be covered exactly: no two tensors share bytes and no bytes are left over.
  std::sort(entries.begin(), entries.end(),
            [](const Entry& a, const Entry& b) { return a.begin < b.begin; });
  uint64_t covered = 0;
  for (size_t i = 0; i < entries.size(); ++i) {
    if (entries[i].begin < covered) {
      return Invalid(absl::StrCat("tensors '", entries[i - 1].name, "' and '", entries[i].name,
                                  "' overlap in the data section"));
    }
    if (entries[i].begin > covered) {
      return Invalid(absl::StrCat("bytes ", covered, "–", entries[i].begin,
                                  " of the data section belong to no tensor"));
    }
    covered = entries[i].end;
  }
  if (covered != data.size()) {
    return Invalid(absl::StrCat("bytes ", covered, "–", data.size(),
                                " of the data section belong to no tensor"));
  }

  for (const Entry& entry : entries) {
    Tensor tensor;
    tensor.shape = entry.shape;
    const size_t count = (entry.end - entry.begin) / entry.element_bytes;
    tensor.data.resize(count);
    const char* p = data.data() + entry.begin;
    for (size_t i = 0; i < count; ++i) {
      tensor.data[i] = DecodeElement(entry.dtype, p + i * entry.element_bytes);
    }
    contents.tensors[entry.name] = std::move(tensor);
  }
  return contents;
}

std::string SerializeSafetensors(const SafetensorsContents& contents) {
  nlohmann::json header = nlohmann::json::object();
  if (!contents.metadata.empty()) header["__metadata__"] = contents.metadata;
  uint64_t offset = 0;
  for (const auto& [name, tensor] : contents.tensors) {
    const uint64_t bytes = tensor.data.size() * sizeof(float);
    header[name] = {
        {"dtype", "F32"}, {"shape", tensor.shape}, {"data_offsets", {offset, offset + bytes}}};
    offset += bytes;
  }
  std::string json = header.dump();
  json.append((8 - json.size() % 8) % 8, ' ');
  std::string out(8, '\0');
  const uint64_t len = json.size();
  std::memcpy(out.data(), &len, 8);
  out += json;
  for (const auto& [name, tensor] : contents.tensors) {
    out.append(reinterpret_cast<const char*>(tensor.data.data()),
               tensor.data.size() * sizeof(float));
  }
  return out;
}

}  // namespace trajpred
