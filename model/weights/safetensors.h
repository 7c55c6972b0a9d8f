// safetensors reading and writing (8-byte little-endian header length, JSON header, raw
// little-endian data), the format PyTorch users write with safetensors.torch.save_file.
//
// The reader trusts nothing in the file: every length and offset is checked before use, and a
// truncated or hostile file yields InvalidArgument naming what is wrong, never an out-of-bounds
// read. F32 is read as is; F64, F16 and BF16 are converted to F32 (values that do not fit in
// F32 become ±Inf and are refused later by the finiteness check of ParamsFromTensors).
#ifndef TRAJPRED_MODEL_WEIGHTS_SAFETENSORS_H_
#define TRAJPRED_MODEL_WEIGHTS_SAFETENSORS_H_

#include <map>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "model/core/model_params.h"

namespace trajpred {

struct SafetensorsContents {
  TensorMap tensors;
  std::map<std::string, std::string> metadata;  // "__metadata__": string → string
};

// What a header may hold; anything beyond is refused before a tree of it is built, so that the
// memory a header costs stays a small multiple of its size. The shipped models' headers are
// 2.1–3.2 KB of 127–188 JSON values; a header is an object of tensor objects whose shape and
// data_offsets are arrays, 3 levels deep, and nothing valid nests deeper.
inline constexpr size_t kMaxSafetensorsHeaderBytes = 1 << 20;
inline constexpr size_t kMaxSafetensorsHeaderValues = 1 << 16;
inline constexpr int kMaxSafetensorsHeaderDepth = 3;

// For files whose header is larger than a weights file's (a training checkpoint keeps its history
// there) and for the fuzzer, whose inputs are too small to reach the defaults.
struct SafetensorsLimits {
  size_t max_header_bytes = kMaxSafetensorsHeaderBytes;
  size_t max_header_values = kMaxSafetensorsHeaderValues;
};

absl::StatusOr<SafetensorsContents> ParseSafetensors(absl::string_view bytes,
                                                     const SafetensorsLimits& limits = {});

// Serialises with the tensors in name order, the header padded with spaces to 8 bytes.
std::string SerializeSafetensors(const SafetensorsContents& contents);

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_WEIGHTS_SAFETENSORS_H_
