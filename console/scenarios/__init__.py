"""The use cases of DESIGN.md as scored scenarios on the simulated home: *Catering for Granny
Annie's comfort* (:mod:`.granny`) and *Welcoming visitors* (:mod:`.welcoming`)."""

from .common import ScenarioError, ScenarioReport
from .feature import ScenarioFeature
from .granny import DEFAULT_TASKS, GrannyAnnie, GrannyTask, TaskResult, load_tasks, mapped_home
from .welcoming import DEFAULT_VISITORS, Visitor, VisitorResult, Welcomer, WelcomingVisitors, load_visitors

__all__ = [
    "DEFAULT_TASKS",
    "DEFAULT_VISITORS",
    "GrannyAnnie",
    "GrannyTask",
    "ScenarioError",
    "ScenarioFeature",
    "ScenarioReport",
    "TaskResult",
    "Visitor",
    "VisitorResult",
    "Welcomer",
    "WelcomingVisitors",
    "load_tasks",
    "load_visitors",
    "mapped_home",
]
