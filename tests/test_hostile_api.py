"""Issue 29, causes 13 to 16: hostile objects at the Python API and at the command line's edges.

* 13: ``FeatureSet.from_blocks`` refuses complex blocks, float supports and a float ``n`` (they were
  cut to their real part or truncated) and takes any iterable (a generator was a bare TypeError);
* 14: path arguments of the wrong type are one InputError (bare TypeErrors before);
* 15: ``--out`` onto a regular file says so ("is not a regular file, not a folder" before);
* 16: Ctrl-C while the command line starts (imports, parser) is exit 130 and one line, not a
  43-line traceback.
"""

from __future__ import annotations

import io
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import netfeat as nf
from netfeat.cli import main
from netfeat.errors import InputError, ProblemFileError
from netfeat.io import load_problem, save_problem

SRC = str(Path(__file__).resolve().parents[1] / "src")


# --- 13: FeatureSet.from_blocks ------------------------------------------------------------------

_B = np.array([[2.0, -1.0], [-1.0, 2.0]])


@pytest.mark.parametrize("n,supports,blocks,match", [
    (3, [np.array([0, 1])], [_B * (1 + 1j)], "'blocks\\[0\\]' must hold real numbers"),
    (3, [np.array([0.0, 1.7])], [_B], "'supports\\[0\\]' must hold integers"),
    (3.9, [np.array([0, 1])], [_B], "'n' parameter must be an int"),
    (3, "01", [_B], "'supports' must be a list"),
    (3, [np.array([0, 1])], 5, "'blocks' must be a list"),
])
def test_from_blocks_refuses_what_it_would_cut(n, supports, blocks, match):
    with pytest.raises(InputError, match=match):
        nf.FeatureSet.from_blocks(n, supports, blocks)


def test_from_blocks_takes_generators_and_lists_alike():
    a = nf.FeatureSet.from_blocks(3, (s for s in [np.array([0, 1]), [1, 2]]), (b for b in [_B, _B.tolist()]))
    b = nf.FeatureSet.from_blocks(3, [np.array([0, 1]), np.array([1, 2])], [_B, _B])
    assert len(a) == 2 and np.array_equal(a.block, b.block) and np.array_equal(a.index, b.index)
    assert np.array_equal(a.sum(), b.sum())


# --- 14: path arguments ----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def problem_file(tmp_path_factory):
    p = nf.random_problem(robots=2, horizon=2, landmarks=12, rng=0)
    return p, save_problem(tmp_path_factory.mktemp("api") / "p.npz", p)


@pytest.mark.parametrize("bad", [3, None, (x for x in "ab"), ["p.npz"], b"", "a\0b"])
def test_load_problem_refuses_a_non_path_in_one_line(bad):
    with pytest.raises(ProblemFileError, match="must be a path|is empty|NUL"):
        load_problem(bad)


def test_open_file_is_refused_with_a_hint(problem_file):
    with open(problem_file[1], "rb") as fh, pytest.raises(ProblemFileError, match="not the open file"):
        load_problem(fh)
    with pytest.raises(InputError, match="not the open file"):
        save_problem(io.BytesIO(), problem_file[0])


@pytest.mark.parametrize("bad", [3, None, (x for x in "ab"), ["p.npz"]])
def test_save_problem_refuses_a_non_path_in_one_line(problem_file, bad):
    with pytest.raises(InputError, match="must be a path"):
        save_problem(bad, problem_file[0])


def test_bytes_paths_work(problem_file, tmp_path):
    p, path = problem_file
    out = save_problem(os.fsencode(tmp_path / "b.npz"), p)
    q = load_problem(os.fsencode(out))
    assert np.array_equal(q.prior, load_problem(path).prior)


# --- 15: --out onto a regular file -------------------------------------------------------------------

@pytest.mark.parametrize("argv", [["run", "--quick", "--no-progress"], ["sweep", "--config", "examples/claims.toml"]])
def test_out_onto_a_regular_file_says_it_is_one(tmp_path, capsys, argv):
    target = tmp_path / "afile"
    target.write_text("keep me\n")
    assert main(argv + ["--out", str(target)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "it is a regular file, not a folder" in err
    assert target.read_text() == "keep me\n"


# --- 16: Ctrl-C during start-up ----------------------------------------------------------------------

_INTERRUPT_AT = textwrap.dedent("""
    import sys, runpy
    target = sys.argv.pop(1)
    class Interrupt:  # a Ctrl-C the moment the import of `target` starts
        def find_spec(self, name, path=None, target_=None):
            if name == target:
                raise KeyboardInterrupt
            return None
    sys.meta_path.insert(0, Interrupt())
    entry = sys.argv.pop(1)
    sys.argv[0] = "netfeat"
    if entry == "module":  # python -m netfeat
        runpy.run_module("netfeat", run_name="__main__", alter_sys=True)
    else:  # the console script: from netfeat.cli import main; sys.exit(main())
        from netfeat.cli import main
        sys.exit(main())
""")


@pytest.mark.parametrize("entry,target", [("module", "numpy"), ("module", "netfeat.cli"), ("module", "argparse"),
                                          ("module", "netfeat.measures"), ("script", "numpy"),
                                          ("script", "netfeat.selection")])
def test_ctrl_c_during_start_up_is_one_line_and_130(problem_file, entry, target):
    r = subprocess.run([sys.executable, "-c", _INTERRUPT_AT, target, entry, "scores", str(problem_file[1])],
                       capture_output=True, text=True, env={**os.environ, "PYTHONPATH": SRC}, timeout=120)
    assert (r.returncode, r.stderr) == (130, "netfeat: interrupted\n")
    assert r.stdout == ""


def test_without_an_interrupt_the_harness_runs_the_command(problem_file):  # the harness itself can pass
    r = subprocess.run([sys.executable, "-c", _INTERRUPT_AT, "no.such.module", "module", "scores",
                        str(problem_file[1])], capture_output=True, text=True, env={**os.environ, "PYTHONPATH": SRC},
                       timeout=120)
    assert r.returncode == 0 and "sum r_f" in r.stdout
