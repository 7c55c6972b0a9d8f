// The byte order of the packed forms (docs/API.md): little-endian IEEE-754 float64 and int32,
// whatever the host's; on a little-endian host a load or store is a copy. Shared by the scene
// and stream codecs, which read and write the same arrays.
#ifndef TRAJPRED_PROTO_CODEC_LITTLE_ENDIAN_H_
#define TRAJPRED_PROTO_CODEC_LITTLE_ENDIAN_H_

#include <bit>
#include <cstdint>
#include <cstring>

namespace trajpred::api {

inline double LoadDouble(const char* p) {
  uint64_t bits = 0;
  if constexpr (std::endian::native == std::endian::little) {
    std::memcpy(&bits, p, sizeof bits);
  } else {
    for (int i = 7; i >= 0; --i) bits = (bits << 8) | static_cast<unsigned char>(p[i]);
  }
  return std::bit_cast<double>(bits);
}

inline void StoreDouble(double value, char* p) {
  uint64_t bits = std::bit_cast<uint64_t>(value);
  if constexpr (std::endian::native == std::endian::little) {
    std::memcpy(p, &bits, sizeof bits);
  } else {
    for (int i = 0; i < 8; ++i, bits >>= 8) p[i] = static_cast<char>(bits & 0xff);
  }
}

inline int32_t LoadInt32(const char* p) {
  uint32_t bits = 0;
  for (int i = 3; i >= 0; --i) bits = (bits << 8) | static_cast<unsigned char>(p[i]);
  return static_cast<int32_t>(bits);
}

inline void StoreInt32(int32_t value, char* p) {
  uint32_t bits = static_cast<uint32_t>(value);
  for (int i = 0; i < 4; ++i, bits >>= 8) p[i] = static_cast<char>(bits & 0xff);
}

}  // namespace trajpred::api

#endif  // TRAJPRED_PROTO_CODEC_LITTLE_ENDIAN_H_
