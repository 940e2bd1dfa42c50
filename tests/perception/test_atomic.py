"""perception.atomic: a file is either the old one or the complete new one."""

import pytest

from perception.atomic import write_atomically, write_bytes_atomically


def test_a_write_that_fails_halfway_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "result.json"
    write_bytes_atomically(path, b'{"accuracy": 0.5}')

    def torn(tmp):
        with open(tmp, "wb") as fh:
            fh.write(b'{"accur')
        raise RuntimeError("worker killed")

    with pytest.raises(RuntimeError, match="worker killed"):
        write_atomically(path, torn)
    assert path.read_bytes() == b'{"accuracy": 0.5}'
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.json"]


def test_writes_into_a_new_folder_and_replaces_the_whole_content(tmp_path):
    path = tmp_path / "cells" / "a.json"
    write_bytes_atomically(path, b"0123456789")
    write_bytes_atomically(path, b"ab")
    assert path.read_bytes() == b"ab"
