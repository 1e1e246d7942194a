"""The use cases of DESIGN.md as scored scenarios on the simulated home: *Catering for Granny
Annie's comfort* (:mod:`.granny`) and *Welcoming visitors* (:mod:`.welcoming`)."""

from .common import ScenarioError, ScenarioReport
from .feature import ScenarioFeature
from .granny import DEFAULT_TASKS, GrannyAnnie, GrannyTask, TaskResult, load_tasks

__all__ = [
    "DEFAULT_TASKS",
    "GrannyAnnie",
    "GrannyTask",
    "ScenarioError",
    "ScenarioFeature",
    "ScenarioReport",
    "TaskResult",
    "load_tasks",
]
