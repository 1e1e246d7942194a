"""Words in, meaning out: ASR, VAD, the frame parser, the dialogue manager, TTS.

The light public surface is re-exported here; the frame parser lives in :mod:`dialogue.nlu`
(``FrameParser.load().parse(text)``), which loads spaCy only when first used.
"""

from .frames import CommandFrame as CommandFrame
from .frames import format_cfr as format_cfr
from .frames import parse_cfr as parse_cfr
from .grounding import Entity as Entity
from .grounding import Grounding as Grounding
from .grounding import WorldModel as WorldModel
from .grounding import ground_frame as ground_frame
from .grounding import ground_result as ground_result
