"""A simulator's next interaction id on disk (the simulator node's `id_file` parameter). No ROS."""
from __future__ import annotations

import os


class IdFile:
    """The next interaction id on disk, so that a simulator restarted after SIGKILL continues after
    every id its predecessor may have published. The runner's own count (what its monitor received)
    is not enough: a killed writer's last samples reach some readers and not others, so the recorder
    can hold an id the runner never saw. One fixed-width pwrite per interaction (a few us): a killed
    process cannot leave it torn, since the bytes are in the page cache once the call returns."""

    WIDTH = 20

    def __init__(self, path: str):
        self.path = path
        try:
            os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
            self.fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as err:
            raise ValueError(f"id_file {path}: cannot open it for writing ({err.strerror}); "
                             "give a writable file path, or '' for none") from None

    def read(self) -> int:
        text = os.pread(self.fd, self.WIDTH + 1, 0).decode(errors="replace").strip()
        if not text:
            return 0  # a new file
        if not text.isdigit():
            raise ValueError(f"id_file {self.path}: {text!r} is not an interaction id (a non-negative integer); "
                             "remove the file to start the count at first_interaction")
        return int(text)

    def write(self, next_id: int) -> None:
        os.pwrite(self.fd, f"{next_id:0{self.WIDTH}d}\n".encode(), 0)

    def close(self) -> None:
        os.close(self.fd)
