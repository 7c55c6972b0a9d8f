// The forward kernels for SSE2, the baseline every x86-64 CPU has.
#define TRAJPRED_KERNEL_NS baseline
#include "model/kernels/forward_kernel.inc"
