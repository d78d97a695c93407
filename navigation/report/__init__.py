"""What a navigation study shows a person: the 3D page where the wire moves through the
vessel (``navigation.html``, offline), the torque windows as a polar plot (PNG), and every
number as JSON. Plotting is imported here only, never by the simulation."""

from ._page import navigation_page
from ._polar import torque_window_figure

__all__ = ["NAVIGATION_FILES", "navigation_outputs", "navigation_page", "torque_window_figure"]

NAVIGATION_FILES = ("navigation.json", "navigation.html", "navigation_torque_windows.png")


def navigation_outputs(study, title: str, subtitle: str = "") -> dict[str, bytes]:
    """File name -> content of a study's outputs (the caller writes them atomically)."""
    import json  # noqa: PLC0415

    note = ("Quasi-static rod: no blood flow, rigid wall, Coulomb friction lagged one step; "
            "no torque lag along the shaft. Stiffness, friction and the force limit: "
            f"{study.mechanics.stiffness_source}; {study.mechanics.friction_source}; "
            f"{study.mechanics.force_limit_source}.")
    return {"navigation.json": (json.dumps(study.to_dict(), indent=1) + "\n").encode(),
            "navigation.html": navigation_page(study, title, subtitle, note).encode("utf-8"),
            "navigation_torque_windows.png": torque_window_figure(study)}
