// The forward kernels for AVX-512F with bf16 products (AVX512_BF16). This file alone is compiled
// with -mavx512f -mavx512bf16 (model/CMakeLists.txt); it runs only where isa.h found both, for
// a model asked to run in Precision::kBf16.
//
// With -mavx512bf16, GCC 12 warns that its own _mm512_undefined_ps (the "self-initialised"
// pass-through of the masked builtins behind _mm512_max_ps and the like) is used uninitialized
// (GCC bug 105593); the value is never read.
#pragma GCC diagnostic ignored "-Wuninitialized"
#define TRAJPRED_KERNEL_NS avx512bf16
#define TRAJPRED_KERNEL_AVX512
#define TRAJPRED_KERNEL_BF16
#include "model/kernels/forward_kernel.inc"
