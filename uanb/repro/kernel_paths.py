"""The CPU kernel paths under which the kit's checked numbers must not change.

BLAS (MKL for torch, OpenBLAS for numpy), numpy's SIMD loops, ATen and oneDNN pick their
kernels by CPU generation, so the same float computation sums in another order on another CPU
and differs in its last bits. Each entry forces this machine onto other kernels;
``python -m uanb test --kernel-paths`` (``make test-kernels``) reruns :data:`KERNEL_PATH_TESTS`
under each, so a number that depends on the CPU fails here before it lands.
"""

from __future__ import annotations

KERNEL_PATHS: dict[str, dict[str, str]] = {
    # the AVX2 kernels of MKL, OpenBLAS and numpy's own SIMD loops, and one thread (the thread
    # count changes how reductions are split)
    "avx2-one-thread": {
        "MKL_ENABLE_INSTRUCTIONS": "AVX2",
        "OPENBLAS_CORETYPE": "Haswell",
        "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",
        "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
    },
    # ATen's scalar kernels, MKL's conditional-reproducibility mode, OpenBLAS's and numpy's
    # generic x86-64 code, and oneDNN without AMX (other bf16 convolution kernels)
    "generic": {
        "ATEN_CPU_CAPABILITY": "default",
        "MKL_CBWR": "COMPATIBLE",
        "OPENBLAS_CORETYPE": "Prescott",
        "NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4 AVX512_ICL AVX512_SPR",
        "ONEDNN_MAX_CPU_ISA": "AVX512_CORE_BF16",
    },
    # a CPU without native bf16, as most students' laptops are: oneDNN and ATen capped at AVX2.
    # The kit must choose fp32 here by itself (uanb.heads.frozen.native_bf16 honours the caps,
    # though the CPU flags may still say bf16) and keep every checked number
    "no-native-bf16": {
        "ONEDNN_MAX_CPU_ISA": "AVX2",
        "ATEN_CPU_CAPABILITY": "avx2",
    },
}
"""oneDNN is not capped at AVX2 in either path: without native bf16 its bf16 convolutions fall
back to reference kernels, about 40 times slower (pick forward 365 ms against 9.5 ms here)."""

KERNEL_PATH_TESTS: tuple[str, ...] = (
    "tests/test_notebooks.py",
    "tests/test_key_numbers.py",
    "tests/test_pretrained_cliport.py",
)
"""Every notebook under nbval with its key numbers, and the CLIPort-style head's checks."""

KERNEL_PATH_EXTRA_TESTS: dict[str, tuple[str, ...]] = {
    "no-native-bf16": ("tests/test_kernel_caps.py",),
}
"""Tests run under one kernel path only, beside :data:`KERNEL_PATH_TESTS`."""

