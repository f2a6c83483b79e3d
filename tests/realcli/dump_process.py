"""A --launch-prefix for the real `ros2 launch`: writes the command line launch built for a node, and
the contents of the parameter files it passes, to $INTUPHYS_DUMP_DIR/<pid>.json instead of starting
the node, then waits for launch's SIGINT. So the real launch evaluates a launch file to the end
(arguments, substitutions, OpaqueFunctions, launch_ros's YAML rule and its temporary parameter files),
and the test compares what it would start with what tests/launchshim says it would."""
import json
import os
import pathlib
import signal
import sys

argv = sys.argv[1:]
files = [argv[i + 1] for i, a in enumerate(argv[:-1]) if a == "--params-file"]
record = {"argv": argv, "params": {f: pathlib.Path(f).read_text() for f in files if os.path.isfile(f)}}
out = pathlib.Path(os.environ["INTUPHYS_DUMP_DIR"], f"{os.getpid()}.json")
out.with_suffix(".tmp").write_text(json.dumps(record))
out.with_suffix(".tmp").rename(out)  # whole, or not there
signal.signal(signal.SIGINT, lambda *_: sys.exit(0))
signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
signal.pause()
