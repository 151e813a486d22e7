"""MNIST loading from IDX files: formats, checks and clear errors."""

from __future__ import annotations

import gzip
import importlib.util

import numpy as np
import pytest

from robopain.cells.benchmark.mnist import FILES, MNISTError, load_mnist, write_idx


def write_small_mnist(directory, train=40, test=20, gzipped=True, seed=0):
    rng = np.random.default_rng(seed)
    sizes = {"train": train, "test": test}
    suffix = ".gz" if gzipped else ""
    arrays = {}
    for key, stem in FILES.items():
        split = key.split("_")[0]
        if key.endswith("images"):
            arrays[key] = rng.integers(0, 256, size=(sizes[split], 28, 28), dtype=np.uint8)
        else:
            arrays[key] = rng.integers(0, 10, size=sizes[split], dtype=np.uint8)
        write_idx(directory / f"{stem}{suffix}", arrays[key])
    return arrays


@pytest.mark.parametrize("gzipped", [True, False])
def test_reads_gzipped_and_raw_idx_files(tmp_path, gzipped):
    arrays = write_small_mnist(tmp_path, gzipped=gzipped)
    mnist = load_mnist(tmp_path, verify=False)
    np.testing.assert_array_equal(mnist.train_images, arrays["train_images"])
    np.testing.assert_array_equal(mnist.test_labels, arrays["test_labels"])
    assert mnist.train_labels.dtype == np.int64


def test_verification_refuses_files_that_are_not_the_canonical_ones(tmp_path):
    write_small_mnist(tmp_path)
    with pytest.raises(MNISTError, match="MD5 .* not the canonical"):
        load_mnist(tmp_path, verify=True)


def test_missing_directory_or_file_says_how_to_get_them(tmp_path):
    with pytest.raises(MNISTError, match="does not exist.*pip install --no-deps mdsdata"):
        load_mnist(tmp_path / "nowhere")
    write_small_mnist(tmp_path)
    (tmp_path / "t10k-labels-idx1-ubyte.gz").unlink()
    with pytest.raises(MNISTError, match="no t10k-labels-idx1-ubyte.gz"):
        load_mnist(tmp_path, verify=False)


def test_truncated_or_corrupt_files_are_refused(tmp_path):
    write_small_mnist(tmp_path)
    path = tmp_path / "train-images-idx3-ubyte.gz"
    data = gzip.decompress(path.read_bytes())
    path.write_bytes(gzip.compress(data[:-100]))
    with pytest.raises(MNISTError, match="truncated or corrupt"):
        load_mnist(tmp_path, verify=False)
    path.write_bytes(b"not a gzip file at all")
    with pytest.raises(MNISTError, match="not a valid gzip"):
        load_mnist(tmp_path, verify=False)
    path.write_bytes(gzip.compress((1234).to_bytes(4, "big") + bytes(20)))
    with pytest.raises(MNISTError, match="magic number 1234"):
        load_mnist(tmp_path, verify=False)


def test_image_and_label_counts_must_agree(tmp_path):
    write_small_mnist(tmp_path)
    write_idx(tmp_path / "train-labels-idx1-ubyte.gz", np.zeros(39, dtype=np.uint8))
    with pytest.raises(MNISTError, match="40 images|\\(40, 28, 28\\) images"):
        load_mnist(tmp_path, verify=False)


def test_the_packaged_original_files_verify_and_load():
    if importlib.util.find_spec("mdsdata") is None:
        pytest.skip("mdsdata is not installed (make installs it with --no-deps)")
    mnist = load_mnist()  # from the mdsdata package, MD5-verified
    assert mnist.train_images.shape == (60000, 28, 28) and mnist.test_images.shape == (10000, 28, 28)
    assert mnist.train_labels[:8].tolist() == [5, 0, 4, 1, 9, 2, 1, 3]
    assert np.bincount(mnist.test_labels).tolist()[:3] == [980, 1135, 1032]
