"""The design learner of a fixed-design run: one body, never moved (the ``default`` baseline,
a hand-chosen body, a search's trial, a retrain)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from codesign.design_learner import BaseDesignLearner, Episode, Now


class FixedDesign(BaseDesignLearner):
    """Trains on ``design`` (physical units) from the first episode to the last."""

    def __init__(self, design: NDArray[np.float64]) -> None:
        self.design = np.asarray(design, dtype=np.float64)

    def install(self, vec_env: Any) -> None:
        vec_env.env_method("set_design", self.design)

    def tell(self, episodes: Sequence[Episode], now: Now) -> bool:
        return False

    def final_design(self) -> NDArray[np.float64]:
        return self.design.copy()
