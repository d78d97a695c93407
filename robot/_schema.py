"""The shipped JSON Schema of the plan document (``robot/data/plan.schema.json``)."""

from __future__ import annotations

import json
from importlib import resources
from typing import Any


def plan_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of a version-1 plan document, as a dict."""
    text = resources.files("robot").joinpath("data/plan.schema.json").read_text("utf-8")
    return json.loads(text)
