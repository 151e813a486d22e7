"""The one device setting every trainer shares."""

from __future__ import annotations

import pytest
import torch

from robopain.devices import check_device_setting, resolve_device, wants_gpu


@pytest.mark.parametrize("setting", ["auto", "cpu", "cuda", "cuda:0", "cuda:3"])
def test_the_settings_spelled_right_pass(setting):
    check_device_setting(setting)


@pytest.mark.parametrize("setting", ["gpu", "CUDA", "cuda:x", "cuda:", "mps", "", 0, None])
def test_a_misspelt_setting_names_the_choices(setting):
    with pytest.raises(ValueError, match=r"models.device must be 'auto', 'cpu', 'cuda' or 'cuda:N', got"):
        check_device_setting(setting, "models.device")


def test_auto_is_cuda_exactly_where_cuda_is_available():
    assert resolve_device("auto").type == ("cuda" if torch.cuda.is_available() else "cpu")
    assert resolve_device("cpu") == torch.device("cpu")
    assert wants_gpu("auto") == torch.cuda.is_available() and wants_gpu("cuda:0") and not wants_gpu("cpu")


@pytest.mark.skipif(torch.cuda.is_available(), reason="CUDA is available here")
def test_naming_cuda_without_it_says_what_would_run():
    with pytest.raises(RuntimeError, match=r"device='cuda' needs CUDA.*use device='auto' or 'cpu'"):
        resolve_device("cuda")


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_a_gpu_index_beyond_the_machine_is_refused():
    with pytest.raises(RuntimeError, match="CUDA device"):
        resolve_device(f"cuda:{torch.cuda.device_count()}")
