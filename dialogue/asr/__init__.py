"""Speech recognition: the `AsrEngine` interface and three engines (pocketsphinx, whisper, vosk).

>>> from dialogue.asr import create_engine
>>> engine = create_engine("pocketsphinx", extra_names=["coffee mug", "living room"])
>>> engine.transcribe(samples, 16000).text                          # doctest: +SKIP

Engines are imported only when created (:data:`ENGINES` names them), so this package is light.
"""

from .base import AsrEngine as AsrEngine
from .base import AsrError as AsrError
from .base import AsrResult as AsrResult
from .base import AsrStream as AsrStream
from .base import AsrUnavailable as AsrUnavailable
from .registry import DEFAULT_ENGINE as DEFAULT_ENGINE
from .registry import ENGINES as ENGINES
from .registry import create_engine as create_engine
