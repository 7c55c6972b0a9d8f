#include "model/dataset/provenance.h"

#include <filesystem>
#include <system_error>

#include "model/dataset/dataset_file.h"
#include "model/weights/sha256.h"

namespace trajpred {
namespace {

namespace fs = std::filesystem;

// `path` relative to `dir` when it lies strictly inside it, else empty.
fs::path Inside(const fs::path& path, const fs::path& dir) {
  const fs::path relative = path.lexically_relative(dir);
  if (relative.empty() || relative == "." || *relative.begin() == "..") return {};
  return relative;
}

}  // namespace

std::string RecordedPath(const std::string& path) {
  const fs::path given(path);
  std::error_code error;
  const fs::path cwd = fs::current_path(error);  // a physical path: no symlinks
  if (error) return given.filename().string();
  // The file itself first, so that every spelling of it inside the directory records the same.
  if (const fs::path physical = fs::weakly_canonical(cwd / given, error); !error) {
    if (fs::path inside = Inside(physical, cwd); !inside.empty()) return inside.string();
  }
  // A path under the directory that a symlink leads out of.
  if (fs::path inside = Inside((cwd / given).lexically_normal(), cwd); !inside.empty()) {
    return inside.string();
  }
  return given.filename().string();
}

std::string DatasetSha256(const Dataset& dataset) { return Sha256Hex(SerializePieces(dataset)); }

}  // namespace trajpred
