"""ROS-free MCAP recording in the rosbag2 layout, and a tolerant reader.

Writing (what `ros2 bag record -s mcap` in Jazzy writes, so that the files open in
Foxglove, `ros2 bag info|play`, mcap-ros2-support and rosbags):

- header profile ``ros2``; a metadata record ``rosbag2`` with ``ROS_DISTRO``;
- one schema per message type, encoding ``ros2msg``, name ``pkg/msg/Name``, data the
  full definition: the type's own .msg text, then for each dependency (depth first,
  sorted, each type once) a line of 80 ``=``, ``MSG: pkg/Name`` and its text;
- one channel per topic, message encoding ``cdr``, metadata ``offered_qos_profiles``
  (the YAML list rosbag2 Jazzy writes) and ``topic_type_hash`` (RIHS01, if known);
- messages in chunks; after each chunk the file is flushed to the OS, so a process
  killed with SIGKILL leaves a prefix of whole chunks that `read_messages` recovers;
- `close()` writes the summary (schemas, channels, statistics, chunk indexes) and,
  for a bag directory (`McapWriter.create_bag`), ``metadata.yaml`` (rosbag2 version 9)
  with every file of the bag, and in ``custom_data`` the interaction ids of the
  /transition messages and the ids missing among them (``intuphys.transition_gap``);
  with parallel environments (``/env0/transition``, ...: each simulator counts its own
  ids) the same per namespace (``intuphys.transition_gap.env0``, see transition_summary).

Continuing a bag: `McapWriter.create_bag` on a directory a killed writer left closes
each of its files where the last whole record ends (`close_truncated`: a DataEnd and
a Footer appended, no summary, so every reader scans it) and records into the next
``<dir>_<k>.mcap``; a finished bag is refused unless asked to append.

Reading: `read_messages(path, topics)` yields `RecordedMessage(topic, type_name,
log_time_ns, data)` (data = the CDR bytes) from a .mcap file or a bag directory (all
its files, in recording order). A truncated file gives its readable prefix and one
`TruncatedMcapWarning`; an empty, corrupt or foreign file (not MCAP, profile not
ros2, encoding not cdr) raises `McapError` naming the file and what is wrong.

This module does not import rclpy (`ros_messages` imports it when called)."""
from .bag import (  # noqa: F401
    bag_files,
    close_truncated,
    default_bag_name,
    new_bag_directory,
    transition_summary,
    write_bag_metadata,
)
from .ids import (  # noqa: F401
    CUSTOM_GAP,
    CUSTOM_IDS,
    CUSTOM_RECOVERED,
    CUSTOM_REPEATED,
    ID_TOPIC,
    IdSet,
    interaction_id,
    is_id_topic,
    is_transition_topic,
)
from .mcapfile import (  # noqa: F401
    COMPRESSION,
    LIBRARY,
    MAGIC,
    PROFILE,
    BagFile,
    McapError,
    RecordedMessage,
    TruncatedMcapWarning,
)
from .reader import read_messages, ros_messages, topic_counts  # noqa: F401
from .schemas import (  # noqa: F401
    INFINITE_NS,
    PRIMITIVES,
    SEPARATOR,
    DefinitionNotFound,
    message_definition,
    qos_profile,
    qos_profiles_yaml,
    type_hash,
)
from .writer import McapWriter  # noqa: F401
