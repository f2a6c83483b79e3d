"""The simulator's id file (intuphys_sim.plumbing.ids): what a restarted simulator continues from."""
import pytest

from intuphys_sim.plumbing.ids import IdFile, NextIds


def test_a_new_file_reads_0_and_a_write_is_read_back(tmp_path):
    path = tmp_path / "state" / "simulator.id"  # the folder is made
    f = IdFile(str(path))
    assert f.read() == NextIds(0, 0, 0)
    # fixed width: a smaller number after a larger one leaves no digits behind
    for k, e, t in ((1, 0, 1), (2, 7, 2), (10**6, 10**5, 10**7), (3, 1, 3)):
        f.write(k, e, t)
        assert f.read() == (k, e, t) and IdFile(str(path)).read() == (k, e, t)
    assert path.read_text() == f"{3:020d} {1:020d} {3:020d}\n"
    f.close()


@pytest.mark.parametrize("text, ids", [(f"{41:020d}\n", (41, 0, 0)),  # before the episode was kept
                                       (f"{41:020d} {6:020d}\n", (41, 6, 0))])  # before the frame was
def test_files_from_before_the_episode_or_the_frame_was_kept_read_as_0_for_it(tmp_path, text, ids):
    path = tmp_path / "simulator.id"
    path.write_text(text)
    assert IdFile(str(path)).read() == NextIds(*ids)


@pytest.mark.parametrize("text", ["twelve\n", "3 x\n", "1 2 3 4\n", "-4\n", "1 2 3.5\n"])
def test_what_is_not_an_id_is_refused_with_the_path(tmp_path, text):
    path = tmp_path / "simulator.id"
    path.write_text(text)
    with pytest.raises(ValueError, match=r"simulator.id: '.+' is not an interaction id, an episode and a frame "
                                         r"\(one to three .*remove the file"):
        IdFile(str(path)).read()


def test_an_unusable_path_is_refused_in_one_line(tmp_path):
    (tmp_path / "afile").write_text("")
    with pytest.raises(ValueError, match=r"afile/simulator.id: cannot open it for writing \(.+\); give a writable"):
        IdFile(str(tmp_path / "afile" / "simulator.id"))  # a folder that is a file
