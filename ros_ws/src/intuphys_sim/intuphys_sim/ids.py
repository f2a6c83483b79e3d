"""A simulator's next interaction id and next episode on disk (the simulator node's `id_file`
parameter). No ROS."""
from __future__ import annotations

import os
from typing import NamedTuple


class NextIds(NamedTuple):
    """What a simulator started on the file continues with."""

    interaction: int  # the next interaction id: after every id the file's writer may have published
    episode: int  # the first episode it may begin: after every episode its writer pushed in


class IdFile:
    """The next interaction id and episode on disk, so that a simulator restarted after SIGKILL continues
    after every id its predecessor may have published, and does not begin an episode number again (with
    `reset_jitter` an episode number is a layout: a repeated one would replay the run's first layouts).
    The runner's own count (what its monitor received) is not enough: a killed writer's last samples
    reach some readers and not others, so the recorder can hold an id the runner never saw. One
    fixed-width pwrite per interaction (a few us): a killed process cannot leave it torn, since the
    bytes are in the page cache once the call returns. A file of one number (written before the
    episode was kept) reads as episode 0."""

    WIDTH = 20

    def __init__(self, path: str):
        self.path = path
        try:
            os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
            self.fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as err:
            raise ValueError(f"id_file {path}: cannot open it for writing ({err.strerror}); "
                             "give a writable file path, or '' for none") from None

    def read(self) -> NextIds:
        text = os.pread(self.fd, 2 * self.WIDTH + 2, 0).decode(errors="replace").strip()
        if not text:
            return NextIds(0, 0)  # a new file
        fields = text.split()
        if len(fields) > 2 or not all(f.isdigit() for f in fields):
            raise ValueError(f"id_file {self.path}: {text!r} is not an interaction id and an episode (one or two "
                             "non-negative integers); remove the file to start the count at first_interaction")
        return NextIds(int(fields[0]), int(fields[1]) if len(fields) == 2 else 0)

    def write(self, next_id: int, next_episode: int) -> None:
        os.pwrite(self.fd, f"{next_id:0{self.WIDTH}d} {next_episode:0{self.WIDTH}d}\n".encode(), 0)

    def close(self) -> None:
        os.close(self.fd)
