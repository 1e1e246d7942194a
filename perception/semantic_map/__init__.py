"""Lifelong semantic map: short-term validation, per-class candidate locations with
probabilities (raised when seen, lowered when the spot is visible and empty), SQLite
persistence, passive and active search. Pure computation on messages."""

from .lifelong import MapConfig as MapConfig
from .lifelong import SemanticMap as SemanticMap
from .lifelong import ShortTermValidator as ShortTermValidator
from .pipeline import FrameResult as FrameResult
from .pipeline import MapPipeline as MapPipeline
from .pipeline import map_config_for as map_config_for
from .search import Location as Location
from .search import Look as Look
from .search import SearchPolicy as SearchPolicy
from .search import Viewpoint as Viewpoint
from .search import plan_active_search as plan_active_search
from .search import search_looks as search_looks
from .search import sighting as sighting
from .search import standing_places as standing_places
from .search import where_is as where_is
from .store import MapStore as MapStore
from .store import MapStoreError as MapStoreError
from .types import HistoryEvent as HistoryEvent
from .types import MapObject as MapObject
from .types import MapUpdate as MapUpdate
