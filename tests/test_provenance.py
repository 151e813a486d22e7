"""What the benchmarks record about the machine they timed on."""

from __future__ import annotations

import torch

from robopain.provenance import VECTOR_FEATURES, machine


def test_machine_names_the_cpu_its_vector_features_and_threads():
    found = machine()
    assert isinstance(found["processor"], str) and found["processor"]
    assert set(found["vector_features"]) <= set(VECTOR_FEATURES)
    assert found["logical_cpus"] >= 1 and found["torch_threads"] == torch.get_num_threads()
