"""Online labelling: :class:`Stream` (scans in, labelled scans out, the batch path's labels),
the replay of a log at its recorded rate, the online mapper, and the outputs of
``dynslam stream`` (an MCAP written as labels are produced, a Foxglove live view)."""

from .stream import LabelledScan, Stream, stream_log

__all__ = ["LabelledScan", "Stream", "stream_log"]
