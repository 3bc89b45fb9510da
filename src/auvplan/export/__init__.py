"""Runs where the field looks at them: Foxglove (MCAP files and a live WebSocket server),
ROS 2 and ROS 1 bags, and a Foxglove layout.

Every exporter reads one renderer-neutral :class:`~auvplan.export.scene.Timeline`, built
from the run log alone by :func:`~auvplan.export.scene.build_timeline`. The writers need
the optional ``viz`` extra (``pip install 'auvplan[viz]'``: foxglove-sdk, rosbags, mcap);
importing this package does not.
"""
