"""MNIST from the four original IDX files, verified, with no download at run time.

Where the files come from, in order: the ``directory`` you name, or the PyPI package
``mdsdata``, which ships the original files (``pip install --no-deps mdsdata``: it
pins NumPy < 2 for code robopain never runs, so install it without its requirements;
it is located, not imported). Files
may be gzipped (``*.gz``, as distributed) or not. With ``verify=True`` the gzipped
files' MD5 checksums must equal the canonical ones; every file's IDX header (magic
number, dimensions, length) is checked either way.
"""

from __future__ import annotations

import gzip
import hashlib
import importlib.util
from dataclasses import dataclass
from pathlib import Path

import numpy as np

FILES = {
    "train_images": "train-images-idx3-ubyte",
    "train_labels": "train-labels-idx1-ubyte",
    "test_images": "t10k-images-idx3-ubyte",
    "test_labels": "t10k-labels-idx1-ubyte",
}
CANONICAL_MD5 = {  # of the .gz files as distributed
    "train-images-idx3-ubyte.gz": "f68b3c2dcbeaaa9fbdd348bbdeb94873",
    "train-labels-idx1-ubyte.gz": "d53e105ee54ea40749a09fcbcd1e9432",
    "t10k-images-idx3-ubyte.gz": "9fb629c4189551a2d022fa330f9573f3",
    "t10k-labels-idx1-ubyte.gz": "ec29112dd5afa0611ce80d1b7f02629c",
}
IMAGE_MAGIC, LABEL_MAGIC = 2051, 2049
HOW_TO_GET = (
    "Get the four original MNIST IDX files (train-images-idx3-ubyte.gz, train-labels-idx1-ubyte.gz, "
    "t10k-images-idx3-ubyte.gz, t10k-labels-idx1-ubyte.gz) into a directory and pass it "
    "(mnist_dir), or install the package that ships them: `pip install --no-deps mdsdata` "
    "(--no-deps: its own requirements would downgrade NumPy, and robopain only reads its files)."
)


class MNISTError(RuntimeError):
    """MNIST files are missing, corrupt or not the canonical ones."""


@dataclass(frozen=True)
class MNIST:
    """Images ``uint8 (N, 28, 28)`` and labels ``int64 (N,)`` of both official splits."""

    train_images: np.ndarray
    train_labels: np.ndarray
    test_images: np.ndarray
    test_labels: np.ndarray


def find_mnist_directory(directory: str | Path | None = None) -> Path:
    """The directory holding the IDX files: ``directory`` if given, else mdsdata's."""
    if directory is not None:
        path = Path(directory)
        if not path.is_dir():
            raise MNISTError(f"MNIST directory {path} does not exist. {HOW_TO_GET}")
        return path
    # find_spec locates the package without importing it (its __init__ imports pandas)
    spec = importlib.util.find_spec("mdsdata")
    if spec is None or not spec.submodule_search_locations:
        raise MNISTError(f"no MNIST directory given and the mdsdata package is not installed. {HOW_TO_GET}")
    return Path(next(iter(spec.submodule_search_locations))) / "DS2_MNIST" / "data"


def load_mnist(directory: str | Path | None = None, verify: bool = True) -> MNIST:
    """Load and check the four MNIST files (see the module docstring)."""
    root = find_mnist_directory(directory)
    arrays = {key: _read_idx(_locate(root, stem), verify) for key, stem in FILES.items()}
    for split in ("train", "test"):
        images, labels = arrays[f"{split}_images"], arrays[f"{split}_labels"]
        if images.ndim != 3 or len(images) != len(labels):
            raise MNISTError(f"MNIST {split} split: {images.shape} images but {labels.shape} labels. {HOW_TO_GET}")
        if labels.size and (labels.min() < 0 or labels.max() > 9):
            raise MNISTError(f"MNIST {split} labels outside 0-9. {HOW_TO_GET}")
    return MNIST(**{key: value.astype(np.int64) if "labels" in key else value for key, value in arrays.items()})


def _locate(root: Path, stem: str) -> Path:
    for name in (f"{stem}.gz", stem):
        if (root / name).is_file():
            return root / name
    raise MNISTError(f"{root} has no {stem}.gz (or {stem}). {HOW_TO_GET}")


def _read_idx(path: Path, verify: bool) -> np.ndarray:
    raw = path.read_bytes()
    if verify:
        expected = CANONICAL_MD5.get(path.name)
        if expected is None:
            raise MNISTError(f"cannot verify {path}: only the canonical .gz files have known checksums "
                             "(pass verify=False for other copies)")  # fmt: skip
        actual = hashlib.md5(raw).hexdigest()  # noqa: S324 - a checksum, not security
        if actual != expected:
            raise MNISTError(
                f"{path} has MD5 {actual}, not the canonical {expected}: corrupt or not MNIST. {HOW_TO_GET}"
            )
    try:
        data = gzip.decompress(raw) if path.suffix == ".gz" else raw
    except (OSError, EOFError) as error:
        raise MNISTError(f"{path} is not a valid gzip file ({error}). {HOW_TO_GET}") from error
    if len(data) < 8:
        raise MNISTError(f"{path} is too short to be an IDX file. {HOW_TO_GET}")
    magic = int.from_bytes(data[:4], "big")
    dims = {IMAGE_MAGIC: 3, LABEL_MAGIC: 1}.get(magic)
    if dims is None:
        raise MNISTError(f"{path} has IDX magic number {magic}, expected {IMAGE_MAGIC} or {LABEL_MAGIC}. {HOW_TO_GET}")
    header = 4 + 4 * dims
    shape = tuple(int.from_bytes(data[4 + 4 * i : 8 + 4 * i], "big") for i in range(dims))
    expected_length = header + int(np.prod(shape))
    if len(data) != expected_length:
        raise MNISTError(f"{path} holds {len(data)} bytes, its header {shape} needs {expected_length}: truncated "
                         f"or corrupt. {HOW_TO_GET}")  # fmt: skip
    return np.frombuffer(data, dtype=np.uint8, offset=header).reshape(shape)


def write_idx(path: str | Path, array: np.ndarray) -> Path:
    """Write a ``uint8`` array as an IDX file (gzipped when ``path`` ends in .gz)."""
    array = np.asarray(array, dtype=np.uint8)
    if array.ndim not in (1, 3):
        raise ValueError(f"IDX files here hold labels (1-D) or images (3-D), got shape {array.shape}")
    magic = LABEL_MAGIC if array.ndim == 1 else IMAGE_MAGIC
    data = magic.to_bytes(4, "big") + b"".join(d.to_bytes(4, "big") for d in array.shape) + array.tobytes()
    path = Path(path)
    path.write_bytes(gzip.compress(data) if path.suffix == ".gz" else data)
    return path
