"""The simulator's id file (intuphys_sim.ids): what a restarted simulator continues from."""
import pytest

from intuphys_sim.ids import IdFile


def test_a_new_file_reads_0_and_a_write_is_read_back(tmp_path):
    path = tmp_path / "state" / "simulator.id"  # the folder is made
    f = IdFile(str(path))
    assert f.read() == 0
    for k in (1, 2, 10**6, 3):  # fixed width: a smaller id after a larger one leaves no digits behind
        f.write(k)
        assert f.read() == k and IdFile(str(path)).read() == k
    assert path.read_text() == f"{3:020d}\n"
    f.close()


def test_what_is_not_an_id_is_refused_with_the_path(tmp_path):
    path = tmp_path / "simulator.id"
    path.write_text("twelve\n")
    with pytest.raises(ValueError, match=r"simulator.id: 'twelve' is not an interaction id .*remove the file"):
        IdFile(str(path)).read()


def test_an_unusable_path_is_refused_in_one_line(tmp_path):
    (tmp_path / "afile").write_text("")
    with pytest.raises(ValueError, match=r"afile/simulator.id: cannot open it for writing \(.+\); give a writable"):
        IdFile(str(tmp_path / "afile" / "simulator.id"))  # a folder that is a file
