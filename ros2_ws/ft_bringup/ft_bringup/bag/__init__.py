"""rosbag2-grade (Jazzy, storage ``mcap``) bag writing and reading, plus ``ft info`` / ``ft recover``.

``BagWriter`` writes crash-tolerant ``.mcap`` files that ``ros2 bag``, ``rosbags`` and ``mcap`` tools
read; ``read_messages`` also reads files of killed writers (no footer); ``decode`` turns CDR bytes into
rclpy messages; ``bag_info`` summarizes a file. CDR bytes of a message: ``ft_msgs_py.cdr.serialize``.
"""

from .reader import BagMessage, bag_info, decode, read_messages
from .writer import BagWriter, TopicSpec

__all__ = ['BagMessage', 'BagWriter', 'TopicSpec', 'bag_info', 'decode', 'read_messages']
