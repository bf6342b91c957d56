"""Trajectories to MCAP: recording the loop's episodes, reading them back, re-rendering them.

`Recorder` (writer.py) is an episode observer of slidebench/loop.py; `read_episodes` (reader.py)
returns recorded episodes as numpy arrays; `python -m slidebench.replay` renders one to a
video or an image strip by restoring its recorded physics states (replay.py). The file layout and
the channels are described in writer.py and schema.py.
"""

from slidebench.record.reader import RecordedEpisode, read_episodes
from slidebench.record.writer import (
    Recorder,
    RunInfo,
    Schedule,
    recorder_from_config,
)

__all__ = ["RecordedEpisode", "Recorder", "RunInfo", "Schedule", "read_episodes",
           "recorder_from_config"]
