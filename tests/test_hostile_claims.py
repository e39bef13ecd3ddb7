"""Issue 29, shared output folders: ``netfeat run`` claims its ``run-NNN`` folder before the trials
run (an exclusive ``.run-NNN.partial`` with its pid), and an interrupted or refused run leaves nothing.

Before, the folder was claimed only after every trial had run, so two runs computed side by side
without either holding a number, and the run's own folder appeared only at the end.
"""

from __future__ import annotations

import os

import netfeat.experiments.casestudy.run as run_module
from netfeat.cli import main
from netfeat.errors import ConfigError


def test_run_folder_is_claimed_before_the_trials_run(tmp_path, monkeypatch, capsys):
    out = tmp_path / "runs"
    seen = []

    def trials(cfg, progress=None):
        seen.append(sorted(p.name for p in out.iterdir()))
        seen.append((out / ".run-001.partial" / run_module.OWNER_FILE).read_text().strip())
        raise KeyboardInterrupt

    monkeypatch.setattr(run_module, "run_case_study", trials)
    assert main(["run", "--quick", "--no-progress", "--out", str(out)]) == 130
    assert seen == [[".run-001.partial"], str(os.getpid())]
    assert not out.exists()  # made by this run, left empty: removed
    capsys.readouterr()


def test_a_second_run_takes_the_next_number_while_the_first_computes(tmp_path, monkeypatch, capsys):
    out = tmp_path / "runs"
    out.mkdir()
    (out / "keep.txt").write_text("x")
    claimed = run_module.new_run_folder(out)  # another run, still computing
    seen = []

    def trials(cfg, progress=None):
        seen.append(sorted(p.name for p in out.iterdir()))
        raise ConfigError("refused")

    monkeypatch.setattr(run_module, "run_case_study", trials)
    assert main(["run", "--quick", "--no-progress", "--out", str(out)]) == 2
    assert seen == [[".run-001.partial", ".run-002.partial", "keep.txt"]]
    assert sorted(p.name for p in out.iterdir()) == [".run-001.partial", "keep.txt"]  # the other run's claim kept
    assert claimed[0].is_dir()
    capsys.readouterr()
