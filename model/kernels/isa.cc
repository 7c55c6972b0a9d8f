#include "model/kernels/isa.h"

#include <cstdio>
#include <cstdlib>
#include <string>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace trajpred {
namespace {

Isa Detect() {
  if (IsaSupported(Isa::kAvx512)) return Isa::kAvx512;
  return IsaSupported(Isa::kAvx2) ? Isa::kAvx2 : Isa::kBaseline;
}

Isa Select() {
  const char* env = std::getenv("TRAJPRED_ISA");
  if (env == nullptr || *env == '\0') return Detect();
  const std::string wanted(env);
  for (Isa isa : kAllIsas) {
    if (wanted != IsaName(isa)) continue;
    if (IsaSupported(isa)) return isa;
    std::fprintf(stderr, "trajpred: TRAJPRED_ISA=%s, but this CPU lacks it; using %s\n", env,
                 std::string(IsaName(Detect())).c_str());
    return Detect();
  }
  std::fprintf(stderr, "trajpred: TRAJPRED_ISA=%s is not baseline, avx2 or avx512; using %s\n", env,
               std::string(IsaName(Detect())).c_str());
  return Detect();
}

}  // namespace

absl::string_view IsaName(Isa isa) {
  switch (isa) {
    case Isa::kBaseline:
      return "baseline";
    case Isa::kAvx2:
      return "avx2";
    case Isa::kAvx512:
      return "avx512";
  }
  return "unknown";
}

bool IsaSupported(Isa isa) {
  switch (isa) {
    case Isa::kBaseline:
      return true;
    case Isa::kAvx2:
      // GCC's CPU detection also checks that the OS saves the registers (XCR0).
      return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
    case Isa::kAvx512:
      return __builtin_cpu_supports("avx512f");
  }
  return false;
}

Isa SelectedIsa() {
  static const Isa isa = Select();
  return isa;
}

absl::string_view PrecisionName(Precision precision) {
  switch (precision) {
    case Precision::kFp32:
      return "fp32";
    case Precision::kBf16:
      return "bf16";
  }
  return "unknown";
}

absl::StatusOr<Precision> ParsePrecision(absl::string_view name) {
  for (Precision precision : {Precision::kFp32, Precision::kBf16}) {
    if (name == PrecisionName(precision)) return precision;
  }
  return absl::InvalidArgumentError(absl::StrCat("precision '", name, "' is not fp32 or bf16"));
}

bool PrecisionSupported(Precision precision) {
  switch (precision) {
    case Precision::kFp32:
      return true;
    case Precision::kBf16:
      // -mavx512bf16 implies AVX512BW, which the compiler may use in that kernel.
      return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
             __builtin_cpu_supports("avx512bf16");
  }
  return false;
}

}  // namespace trajpred
