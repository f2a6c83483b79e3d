"""The simulator's id file (intuphys_sim.ids): what a restarted simulator continues from."""
import pytest

from intuphys_sim.ids import IdFile, NextIds


def test_a_new_file_reads_0_and_a_write_is_read_back(tmp_path):
    path = tmp_path / "state" / "simulator.id"  # the folder is made
    f = IdFile(str(path))
    assert f.read() == NextIds(0, 0)
    # fixed width: a smaller number after a larger one leaves no digits behind
    for k, e in ((1, 0), (2, 7), (10**6, 10**5), (3, 1)):
        f.write(k, e)
        assert f.read() == (k, e) and IdFile(str(path)).read() == (k, e)
    assert path.read_text() == f"{3:020d} {1:020d}\n"
    f.close()


def test_a_file_of_one_id_from_before_the_episode_was_kept_reads_as_episode_0(tmp_path):
    path = tmp_path / "simulator.id"
    path.write_text(f"{41:020d}\n")
    assert IdFile(str(path)).read() == NextIds(41, 0)


@pytest.mark.parametrize("text", ["twelve\n", "3 x\n", "1 2 3\n", "-4\n"])
def test_what_is_not_an_id_is_refused_with_the_path(tmp_path, text):
    path = tmp_path / "simulator.id"
    path.write_text(text)
    with pytest.raises(ValueError, match=r"simulator.id: '.+' is not an interaction id and an episode .*remove the file"):
        IdFile(str(path)).read()


def test_an_unusable_path_is_refused_in_one_line(tmp_path):
    (tmp_path / "afile").write_text("")
    with pytest.raises(ValueError, match=r"afile/simulator.id: cannot open it for writing \(.+\); give a writable"):
        IdFile(str(tmp_path / "afile" / "simulator.id"))  # a folder that is a file
