// Which instruction set the forward kernels use, chosen once per process at run time, never by
// the build host: the widest of AVX-512F, AVX2 with FMA, and the SSE2 baseline of every x86-64
// CPU that this CPU (and its OS) supports. The environment variable
// TRAJPRED_ISA=baseline|avx2|avx512 overrides the detection (for comparison, for tests, or to
// keep AVX-512 off a CPU that slows its clock for it); a value that is not one of these, or a
// set this CPU lacks, is reported once on stderr, naming the variable, and the detected set is
// used instead.
#ifndef TRAJPRED_MODEL_KERNELS_ISA_H_
#define TRAJPRED_MODEL_KERNELS_ISA_H_

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace trajpred {

enum class Isa {
  kBaseline,  // SSE2
  kAvx2,      // AVX2 + FMA
  kAvx512,    // AVX-512F
};

// Every set, narrowest first.
inline constexpr Isa kAllIsas[] = {Isa::kBaseline, Isa::kAvx2, Isa::kAvx512};

// "baseline", "avx2" or "avx512".
absl::string_view IsaName(Isa isa);

// Whether this CPU can run the kernels of `isa`.
bool IsaSupported(Isa isa);

// The set the process uses: detection and TRAJPRED_ISA, evaluated on the first call.
Isa SelectedIsa();

// The arithmetic of a model's forward pass, chosen per model (fp32 unless asked): kBf16 holds
// the weights of every layer but the embedding in bf16 and rounds each product's inputs to
// bf16, summing in fp32 (model/kernels/forward_kernel.inc). It has one kernel, for CPUs with
// AVX-512F and AVX512_BF16, which TRAJPRED_ISA does not affect.
enum class Precision {
  kFp32,
  kBf16,
};

// "fp32" or "bf16".
absl::string_view PrecisionName(Precision precision);

// The precision named "fp32" or "bf16"; InvalidArgument naming the text otherwise.
absl::StatusOr<Precision> ParsePrecision(absl::string_view name);

// Whether this CPU can run `precision`'s kernels (fp32: always).
bool PrecisionSupported(Precision precision);

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_KERNELS_ISA_H_
