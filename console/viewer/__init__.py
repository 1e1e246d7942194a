"""The viser 3D view and its GUI panels."""

from .app import ViewerApp as ViewerApp
