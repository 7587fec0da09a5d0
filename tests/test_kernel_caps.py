"""Under kernel caps that leave no native bf16 (the ``no-native-bf16`` kernel path of
``make test-kernels``), the kit detects it and chooses fp32 by itself."""

from __future__ import annotations

import os

import pytest

CAPPED = os.environ.get("ONEDNN_MAX_CPU_ISA", "").upper() == "AVX2"


def test_capped_kernels_read_as_no_native_bf16_whatever_the_cpu_flags_say():
    if not CAPPED:
        pytest.skip("runs under the no-native-bf16 kernel path of `make test-kernels` (ONEDNN_MAX_CPU_ISA=AVX2)")
    import torch

    from uanb.heads.frozen import default_precision, native_bf16

    flags_say = bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    print(f"oneDNN's own check says bf16 {'is' if flags_say else 'is not'} supported; under the caps the kit says "
          f"{'native' if native_bf16() else 'no native'} bf16")
    assert native_bf16() is False and default_precision() == "fp32"


def test_a_bf16_long_job_is_refused_under_the_caps():
    if not CAPPED:
        pytest.skip("runs under the no-native-bf16 kernel path of `make test-kernels` (ONEDNN_MAX_CPU_ISA=AVX2)")
    from uanb.heads.frozen import require_native_bf16

    with pytest.raises(ValueError, match="--precision fp32"):
        require_native_bf16(True, "pretraining")
    require_native_bf16(False, "pretraining")
