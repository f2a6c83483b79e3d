"""A simulator's next interaction id, next episode and simulation frame on disk (the simulator node's
`id_file` parameter). No ROS."""
from __future__ import annotations

import os
from typing import NamedTuple


class NextIds(NamedTuple):
    """What a simulator started on the file continues with."""

    interaction: int  # the next interaction id: after every id the file's writer may have published
    episode: int  # the first episode it may begin: after every episode its writer pushed in
    frame: int = 0  # the simulation frame its clock continues from: its writer's last published stamp


class IdFile:
    """The next interaction id, episode and sim-time frame on disk, so that a simulator restarted after
    SIGKILL continues after every id its predecessor may have published, and does not begin an episode
    number again (with `reset_jitter` an episode number is a layout: a repeated one would replay the run's
    first layouts).
    The runner's own count (what its monitor received) is not enough: a killed writer's last samples
    reach some readers and not others, so the recorder can hold an id the runner never saw. The frame
    keeps the simulation time going on: a successor whose /clock and stamps began at 0 again would send
    every use_sim_time reader (RViz, tf2's buffers, a sim-time timer) back in time. One fixed-width
    pwrite per interaction (a few us): a killed process cannot leave it torn, since the bytes are in the
    page cache once the call returns. Files written before the episode or the frame was kept (one or two
    numbers) read as episode 0 and frame 0."""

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
        text = os.pread(self.fd, 3 * self.WIDTH + 3, 0).decode(errors="replace").strip()
        if not text:
            return NextIds(0, 0, 0)  # a new file
        fields = text.split()
        if len(fields) > 3 or not all(f.isdigit() for f in fields):
            raise ValueError(f"id_file {self.path}: {text!r} is not an interaction id, an episode and a frame (one to "
                             "three non-negative integers); remove the file to start the count at first_interaction")
        return NextIds(*(int(f) for f in fields), *(0,) * (3 - len(fields)))

    def write(self, next_id: int, next_episode: int, frame: int) -> None:
        w = self.WIDTH
        os.pwrite(self.fd, f"{next_id:0{w}d} {next_episode:0{w}d} {frame:0{w}d}\n".encode(), 0)

    def close(self) -> None:
        os.close(self.fd)
