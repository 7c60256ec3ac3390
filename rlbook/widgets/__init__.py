"""ipywidgets explorers (sliders for gamma, alpha, epsilon ...) built on rlbook."""

from rlbook.widgets.base import (
    RECIPE_MIME,
    FigureExplorer,
    explorer_from_recipe,
    figure_png,
    render_frames,
)
from rlbook.widgets.explorers import (
    ROBOT_EPISODE,
    cliff_td_explorer,
    discount_explorer,
    gridworld_gamma_explorer,
)

__all__ = [
    "RECIPE_MIME",
    "ROBOT_EPISODE",
    "FigureExplorer",
    "cliff_td_explorer",
    "discount_explorer",
    "explorer_from_recipe",
    "figure_png",
    "gridworld_gamma_explorer",
    "render_frames",
]
