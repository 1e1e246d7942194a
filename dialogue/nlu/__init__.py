"""The NLU frame parser: sentences -> HuRIC command frames (two CRFs over spaCy analyses)."""

from .parser import FrameParser as FrameParser
from .parser import ParsedElement as ParsedElement
from .parser import ParsedFrame as ParsedFrame
from .parser import ParseResult as ParseResult
from .training import train_parser as train_parser
