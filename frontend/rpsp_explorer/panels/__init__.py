"""The explorer's panels, one class per tab of the side panel (the Design tab holds two: the front
section, then the design inputs): each builds its controls and does its tab's work over the browser's
:class:`~rpsp_explorer.state.SessionState`; :class:`~rpsp_explorer.session.Session` wires them together."""

from .compare import ComparePanel
from .design import DesignPanel
from .front import FrontPanel
from .jobs import JobsPanel
from .motion import MotionPanel
from .pose import PosePanel
from .workspace import WorkspacePanel

__all__ = ["ComparePanel", "DesignPanel", "FrontPanel", "JobsPanel", "MotionPanel", "PosePanel",
           "WorkspacePanel"]
