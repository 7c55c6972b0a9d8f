// The forward kernels for AVX2 and FMA. This file alone is compiled with -mavx2 -mfma
// (model/CMakeLists.txt); it runs only where isa.h found both.
#define TRAJPRED_KERNEL_NS avx2
#define TRAJPRED_KERNEL_AVX2
#include "model/kernels/forward_kernel.inc"
