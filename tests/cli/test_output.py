"""Output folders: the report's merge into a shared folder such as reports/."""

import pytest

from wmrctl.output import MARKER, OutputError, staged_folder


def _wmrctl_folder(path, files):
    path.mkdir()
    (path / MARKER).write_text("x")
    for name, text in files.items():
        (path / name).write_text(text)
    return path


def test_merge_replaces_only_what_the_run_wrote(tmp_path):
    """With merge, a run's files replace their old versions and other tools' files stay."""
    dest = _wmrctl_folder(tmp_path / "reports", {"README.md": "old", "benchmarks.md": "theirs"})
    with staged_folder(dest, force=True, merge=True) as stage:
        (stage / "README.md").write_text("new")
        (stage / "fig.png").write_text("png")
    assert (dest / "README.md").read_text() == "new"
    assert (dest / "fig.png").read_text() == "png"
    assert (dest / "benchmarks.md").read_text() == "theirs"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["reports"]  # no staging left over


def test_merge_still_needs_force_and_a_wmrctl_folder(tmp_path):
    """Merging never touches a non-empty folder without --force, nor one wmrctl did not write."""
    dest = _wmrctl_folder(tmp_path / "reports", {"README.md": "old"})
    with pytest.raises(OutputError, match="--force"), staged_folder(dest, merge=True):
        pass
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep")
    with pytest.raises(OutputError, match="not written by wmrctl"):
        with staged_folder(foreign, force=True, merge=True):
            pass
    assert (foreign / "notes.txt").read_text() == "keep"


def test_a_failed_merge_leaves_the_folder_as_it_was(tmp_path):
    """An error while the run writes leaves every old file in place and no staging folder."""
    dest = _wmrctl_folder(tmp_path / "reports", {"README.md": "old"})
    with pytest.raises(RuntimeError), staged_folder(dest, force=True, merge=True) as stage:
        (stage / "README.md").write_text("half")
        raise RuntimeError("simulated crash")
    assert (dest / "README.md").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["reports"]


def test_the_first_refusal_already_says_which_case_it_is(tmp_path):
    """Without --force, a foreign folder is refused as foreign (--force would not help), and a
    wmrctl folder as replaceable with --force: the two messages never contradict each other."""
    from wmrctl.output import check_destination

    foreign = tmp_path / "mydata"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep")
    with pytest.raises(OutputError) as err:
        check_destination(foreign)
    assert "not written by wmrctl" in str(err.value) and "even with --force" in str(err.value)
    ours = _wmrctl_folder(tmp_path / "ours", {"metrics.csv": "x"})
    with pytest.raises(OutputError) as err:
        check_destination(ours)
    assert "use --force" in str(err.value) and "not written" not in str(err.value)
    assert check_destination(ours, force=True) == ours
