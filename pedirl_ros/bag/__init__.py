"""MCAP recordings: writing (the recorder's) and reading (offline analysis); no rclpy.

- `errors`: BagError, the one family of errors of this package (SchemaError is one of them);
- `reader`: BagReader, an MCAP file opened for reading (summary, messages in log-time order);
- `writer`: BagWriter, a rosbag2-style MCAP file written from CDR messages;
- `contract`: the pedirl topics and their types, and EpisodeStream, the episodes of a recording;
- `episodes`: what the topics mean, as the pure logic that rebuilds episodes from decoded messages;
- `cdr`: the hand-written CDR codecs of the contract's messages; `schemas`: message definitions;
- `export`: one topic as table rows; `recover`: rewriting a truncated recording; `synthetic`: recordings
  with a known truth, for tests.

The names below are loaded on first use: importing `pedirl_ros.bag.errors` does not import mcap.
"""

from pedirl_ros._exports import lazy_exports

_EXPORTS = {
    "BagError": "errors",
    "SchemaError": "errors",
    "BagReader": "reader",
    "BagWriter": "writer",
    "EpisodeStream": "contract",
    "Episode": "episodes",
    "contract_topics": "contract",
    "export_topic": "export",
    "write_synthetic": "synthetic",
}

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
