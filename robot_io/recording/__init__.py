"""Recording sessions: ROS 2 messages in MCAP (chunked, compressed, crash-tolerant) and Rerun.

Public surface; the rerun sink is imported only when asked for (it needs rerun-sdk).
"""

from .mcap_io import McapConfig as McapConfig
from .mcap_io import McapMessage as McapMessage
from .mcap_io import McapScan as McapScan
from .mcap_io import McapWriter as McapWriter
from .mcap_io import RecordingError as RecordingError
from .mcap_io import iter_mcap as iter_mcap
from .mcap_io import scan_mcap as scan_mcap
from .recorder import McapSink as McapSink
from .recorder import RecordingBackend as RecordingBackend
from .recorder import recording_backend as recording_backend
