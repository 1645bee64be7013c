"""The one atomic writer (all of a file or nothing), and the optional parts' import errors."""

import pytest

from sgpo_sb3.common.files import atomic_path, atomic_write


def test_atomic_write_replaces_the_whole_file_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "deep" / "result.json"
    atomic_write(target, "first")
    atomic_write(target, b"second")
    assert target.read_text() == "second" and sorted(p.name for p in target.parent.iterdir()) == ["result.json"]


def test_a_writer_that_fails_leaves_the_old_content(tmp_path):
    target = tmp_path / "model.zip"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as temporary:
            temporary.write_text("half")
            raise RuntimeError("killed mid-write")
    assert target.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["model.zip"]


def test_a_missing_extra_is_named():
    from sgpo_sb3.common.extras import MissingExtraError, require

    with pytest.raises(MissingExtraError, match=r'pip install "sgpo\[report\]"'):
        require("no_such_package_for_sgpo", "report", "a study report")
    assert require("json", "report", "a study report").dumps([]) == "[]"
