// The forward kernels for AVX-512F. This file alone is compiled with -mavx512f
// (model/CMakeLists.txt); it runs only where isa.h found it.
#define TRAJPRED_KERNEL_NS avx512
#define TRAJPRED_KERNEL_AVX512
#include "model/kernels/forward_kernel.inc"
