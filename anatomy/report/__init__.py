"""The plan where clinicians look: a self-contained 3D report (``report.html``) and
3D Slicer files (markups curves, the shaped wire as a model).

Uses plancore's and anatomy's types; nothing in plancore or the rest of anatomy imports
it. plotly is imported only when a report is written.
"""

from ._files import SLICER_FOLDER, write_plan_views
from ._geometry import decimated, resample_polyline, tube_surface
from ._html import build_figure, write_report_html
from ._scene import PlanScene, scene_from_points, scene_from_target
from ._slicer import SCHEMA_URL, markups_document, write_markups, write_stl_model

__all__ = [
    "SCHEMA_URL",
    "SLICER_FOLDER",
    "PlanScene",
    "build_figure",
    "decimated",
    "markups_document",
    "resample_polyline",
    "scene_from_points",
    "scene_from_target",
    "tube_surface",
    "write_markups",
    "write_plan_views",
    "write_report_html",
    "write_stl_model",
]
