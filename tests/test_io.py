"""netfeat-problem-v1 files: round trip and every rejected input."""

from __future__ import annotations

import os

import numpy as np
import pytest

import netfeat as nf
from netfeat import InputError, ProblemFileError, load_problem, save_problem
from netfeat.io import SCENE_KEYS


@pytest.fixture(scope="module")
def saved(tmp_path_factory, small_problem):
    path = tmp_path_factory.mktemp("io") / "small.npz"
    save_problem(path, small_problem)
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    return path, arrays


def _write(tmp_path, arrays, name="bad.npz"):
    path = tmp_path / name
    np.savez(path, **arrays)
    return path


def _assert_same_problem(a: nf.Problem, b: nf.Problem):
    np.testing.assert_array_equal(a.prior, b.prior)
    for attr in ("ptr", "index", "block_ptr", "block", "ids"):
        np.testing.assert_array_equal(getattr(a.features, attr), getattr(b.features, attr))
    assert (a.features.probability is None) == (b.features.probability is None)
    if a.features.probability is not None:
        np.testing.assert_array_equal(a.features.probability, b.features.probability)
    for attr in ("dynamics", "network"):
        x, y = getattr(a, attr), getattr(b, attr)
        assert (x is None) == (y is None)
        if x is not None:
            np.testing.assert_array_equal(x, y)
    assert set(a.scene or {}) == set(b.scene or {})
    for k in a.scene or {}:
        np.testing.assert_array_equal(a.scene[k], b.scene[k])


def test_round_trip_scene_problem(saved, small_problem):
    path, arrays = saved
    assert set(SCENE_KEYS) <= set(arrays)
    assert int(arrays["format_version"]) == 1
    assert arrays["feature_index"].dtype == np.int64 and arrays["prior"].dtype == np.float64
    assert arrays["visible"].dtype == bool
    back = load_problem(path)
    _assert_same_problem(small_problem, back)
    assert back.scene["positions"].shape == (5, 3, 3)
    np.testing.assert_array_equal(nf.leverage_scores(back).r, nf.leverage_scores(small_problem).r)


def test_round_trip_plain_problem(tmp_path, synthetic_problem):
    p = synthetic_problem.with_features(
        synthetic_problem.features.with_probability(np.linspace(0.1, 1.0, synthetic_problem.m)))
    path = save_problem(tmp_path / "plain.npz", p)
    back = load_problem(path)
    _assert_same_problem(p, back)
    assert back.scene is None and back.dynamics is None
    # no temporary file is left beside the target
    assert os.listdir(tmp_path) == ["plain.npz"]


def test_round_trip_horizon_one(tmp_path):
    """Regression: a horizon of one step (M = 1) used to crash in motion_information."""
    p = nf.random_problem(robots=2, horizon=1, landmarks=30, rng=3)
    assert p.n == 12
    _assert_same_problem(p, load_problem(save_problem(tmp_path / "m1.npz", p)))


def test_save_replaces_atomically_and_refuses_missing_folder(tmp_path, small_problem, synthetic_problem):
    target = tmp_path / "p.npz"
    save_problem(target, small_problem)
    save_problem(target, synthetic_problem)
    assert load_problem(target).n == synthetic_problem.n
    assert os.listdir(tmp_path) == ["p.npz"]
    with pytest.raises(InputError, match="the folder .* does not exist"):
        save_problem(tmp_path / "missing" / "p.npz", small_problem)
    assert not (tmp_path / "missing").exists()
    assert os.listdir(tmp_path) == ["p.npz"]


# ---------------------------------------------------------------------------- rejected contents
def _indefinite(arrays):
    a = dict(arrays)
    blk = a["feature_block"].copy()
    s = a["feature_ptr"][1] - a["feature_ptr"][0]
    B = blk[:s * s].reshape(s, s)
    B -= 2.0 * np.abs(B).max() * np.eye(s)
    blk[:s * s] = B.ravel()
    a["feature_block"] = blk
    return a


def _asymmetric(arrays):
    a = dict(arrays)
    blk = a["feature_block"].copy()
    blk[1] += 1.0  # entry (0, 1) of feature 0 only
    a["feature_block"] = blk
    return a


def _set(key, fn):
    def edit(arrays):
        a = dict(arrays)
        a[key] = fn(a[key].copy())
        return a
    return edit


def _drop(key):
    def edit(arrays):
        a = dict(arrays)
        del a[key]
        return a
    return edit


def _nan_at(i):
    def fn(x):
        x.flat[i] = np.nan
        return x
    return fn


def _swap_first_two_indices(x):
    x[[0, 1]] = x[[1, 0]]
    return x


def _repeat_first_index(x):
    x[1] = x[0]
    return x


def _bad_ptr_length(a):
    a = dict(a)
    a["feature_block_ptr"] = a["feature_block_ptr"][:-1]
    return a


def _not_pd_prior(a):
    a = dict(a)
    a["prior"] = a["prior"] - 2 * np.linalg.eigvalsh(a["prior"])[-1] * np.eye(len(a["prior"]))
    a["dynamics"] = a["prior"] - a["network"]
    return a


def _asym_prior(a):
    a = dict(a)
    P = a["prior"].copy()
    P[0, 1] += 1.0
    a["prior"] = P
    return a


def _inconsistent_prior(a):
    a = dict(a)
    a["prior"] = a["prior"] + np.eye(len(a["prior"]))
    return a


def _block_count(a):
    a = dict(a)
    a["feature_block"] = a["feature_block"][:-1]
    bp = a["feature_block_ptr"].copy()
    bp[-1] -= 1
    a["feature_block_ptr"] = bp
    return a


BAD_CONTENTS = [
    ("nan-prior", _set("prior", _nan_at(0)), r"'prior' contains 1 non-finite value"),
    ("inf-block", _set("feature_block", _nan_at(5)), r"'feature_block' contains 1 non-finite value"),
    ("nan-scene", _set("landmarks", _nan_at(2)), r"'landmarks' contains non-finite values"),
    ("asym-block", _asymmetric, r"Feature 0: its block is not symmetric"),
    ("indef-block", _indefinite, r"Feature 0: its block is indefinite"),
    ("asym-prior", _asym_prior, r"'prior' is not symmetric"),
    ("prior-not-pd", _not_pd_prior, r"'prior' is not positive definite"),
    ("prior-not-sum", _inconsistent_prior, r"'prior' must equal 'dynamics' \+ 'network'"),
    ("index-high", _set("feature_index", lambda x: x + 1000), r"'feature_index' holds indices outside \[0, 44\]"),
    ("index-negative", _set("feature_index", lambda x: x - 1000), r"indices outside \[0, 44\]"),
    ("index-unsorted", _set("feature_index", _swap_first_two_indices), r"Feature 0: its support indices must be sorted and unique"),
    ("index-repeated", _set("feature_index", _repeat_first_index), r"Feature 0: its support indices must be sorted and unique"),
    ("ptr-not-increasing", _set("feature_ptr", lambda x: x[::-1].copy()), r"'feature_ptr' must start at 0, be non-decreasing"),
    ("block-ptr-length", _bad_ptr_length, r"both must have m \+ 1 entries"),
    ("block-size", _block_count, r"Feature 24: its block has .* entries but its support has .* indices \(need s\^2\)"),
    ("prior-not-square", _set("prior", lambda x: x[:, :-1].copy()), r"'prior' must be a square \(n, n\) array"),
    ("dynamics-shape", _set("dynamics", lambda x: x[:-1, :-1].copy()), r"'dynamics' must have shape \(45, 45\)"),
    ("positions-vs-n", _set("positions", lambda x: x[:-1].copy()), r"so n should be 36, but the prior is 45 x 45"),
    ("landmarks-shape", _set("landmarks", lambda x: x[:-1].copy()), r"'landmarks' must have shape \(25, 3\)"),
    ("visible-shape", _set("visible", lambda x: x[:, :-1].copy()), r"'visible' must have shape \(25, 5, 3\)"),
    ("ids-length", _set("feature_id", lambda x: x[:-1].copy()), r"'feature_id' must have shape \(25,?\)"),
    ("index-dtype", _set("feature_index", lambda x: x.astype(float)), r"'feature_index' has dtype float64; expected int64"),
    ("visible-dtype", _set("visible", lambda x: x.astype(float)), r"'visible' has dtype float64; expected bool"),
    ("missing-index", _drop("feature_index"), r"has no 'feature_index' array"),
    ("missing-prior", _drop("prior"), r"has no 'prior' array"),
    ("missing-version", _drop("format_version"), r"has no 'format_version'"),
    ("version-3-without-factors", _set("format_version", lambda x: np.int64(3)), r"has no 'feature_factor_rows' array"),
    ("version-4", _set("format_version", lambda x: np.int64(4)), r"has format_version 4; this netfeat reads versions 1, 2, 3"),
    ("version-2-dense", _set("format_version", lambda x: np.int64(2)), r"has no 'prior_data' array"),
    ("version-array", _set("format_version", lambda x: np.array([1])), r"has format_version \[1\]"),
    ("version-text", _set("format_version", lambda x: np.array("netfeat-problem-v1")),
     r"has format_version netfeat-problem-v1; this netfeat reads versions 1, 2, 3"),
    ("version-nan", _set("format_version", lambda x: np.array(np.nan)), r"has format_version nan; this netfeat reads"),
    ("version-float", _set("format_version", lambda x: np.array(1.5)), r"has format_version 1.5; this netfeat reads"),
    ("probability-range", lambda a: {**a, "feature_probability": np.full(25, 1.5)}, r"'feature_probability' must lie in \[0, 1\]"),
]


@pytest.mark.parametrize("edit,match", [c[1:] for c in BAD_CONTENTS], ids=[c[0] for c in BAD_CONTENTS])
def test_rejected_contents(tmp_path, saved, edit, match):
    _, arrays = saved
    path = _write(tmp_path, edit(arrays))
    with pytest.raises(ProblemFileError, match=match):
        load_problem(path)


def test_the_unedited_arrays_load(tmp_path, saved):
    """Control for test_rejected_contents: re-writing the arrays unchanged is accepted."""
    _, arrays = saved
    assert load_problem(_write(tmp_path, dict(arrays))).m == 25


@pytest.mark.parametrize("fraction", [0.0, 0.001, 0.3, 0.9, 0.9999])
def test_truncated_file(tmp_path, saved, fraction):
    path, _ = saved
    raw = path.read_bytes()
    cut = tmp_path / "cut.npz"
    cut.write_bytes(raw[:int(len(raw) * fraction)])
    with pytest.raises(ProblemFileError, match=r"is not a netfeat-problem-v1 file \(not a readable \.npz"):
        load_problem(cut)


def test_corrupted_member(tmp_path, saved):
    path, _ = saved
    raw = bytearray(path.read_bytes())
    start = raw.find(b"prior.npy") + 200  # inside the prior's data, past its local header
    raw[start:start + 64] = bytes(b ^ 0xFF for b in raw[start:start + 64])
    bad = tmp_path / "flipped.npz"
    bad.write_bytes(bytes(raw))
    with pytest.raises(ProblemFileError, match=r"array 'prior' is unreadable .*truncated or corrupt"):
        load_problem(bad)


def test_foreign_files(tmp_path):
    text = tmp_path / "notes.txt"
    text.write_text("netfeat-problem-v1? no, just some notes\n")
    with pytest.raises(ProblemFileError, match="is not a netfeat-problem-v1 file"):
        load_problem(text)
    npy = tmp_path / "matrix.npy"
    np.save(npy, np.eye(3))
    with pytest.raises(ProblemFileError, match=r"is a single \.npy array, not a netfeat-problem-v1 \.npz file"):
        load_problem(npy)
    other = tmp_path / "other.npz"
    np.savez(other, weights=np.ones(3))
    with pytest.raises(ProblemFileError, match="has no 'format_version'"):
        load_problem(other)
    objects = tmp_path / "objects.npz"
    np.savez(objects, format_version=np.int64(1), prior=np.array([{"a": 1}], dtype=object))
    with pytest.raises(ProblemFileError, match="array 'prior' is unreadable"):
        load_problem(objects)
    with pytest.raises(ProblemFileError, match="does not exist"):
        load_problem(tmp_path / "nowhere.npz")
    with pytest.raises(ProblemFileError, match="does not exist"):
        load_problem(tmp_path)  # a folder


def test_errors_are_value_errors():
    assert issubclass(ProblemFileError, InputError) and issubclass(ProblemFileError, ValueError)
    assert issubclass(nf.NotPositiveDefiniteError, ValueError)


def test_problem_constructor_rejects_bad_input(synthetic_problem):
    fs = synthetic_problem.features
    with pytest.raises(InputError, match="the prior is 5 x 5"):
        nf.Problem(np.eye(5), fs)
    with pytest.raises(nf.NotPositiveDefiniteError, match="'prior' is not positive definite"):
        nf.Problem(np.diag([1.0] * 17 + [-1.0]), fs)
    with pytest.raises(InputError, match="'features' must be a FeatureSet"):
        nf.Problem(np.eye(18), [np.eye(2)])
    with pytest.raises(InputError, match=r"Selected positions must lie in \[0, 8\]"):
        synthetic_problem.information([9])
    with pytest.raises(InputError, match="give one block per support"):
        nf.FeatureSet.from_blocks(4, [np.array([0, 1])], [])
    with pytest.raises(InputError, match="does not match its support of 2 indices"):
        nf.FeatureSet.from_blocks(4, [np.array([0, 1])], [np.eye(3)])
