"""The clock of a co-design run: which phase the training is in, by the step count.

A :class:`~codesign.presets.Schedule` gives the phases as fractions of the budget. With a
``gate`` the warm-up lasts until the policy passes it (or until the deadline), and the rest of
the schedule moves by the same delay: :class:`DesignClock` keeps the step at which the design
phase began and answers with the schedule shifted accordingly.
"""

from __future__ import annotations

from dataclasses import dataclass

from codesign.presets import Schedule

#: The phases of a co-design run, in order.
PHASES = ("warmup", "design", "finetune")


@dataclass
class DesignClock:
    """The phase of a run at each step, and when its design phase began.

    Attributes:
        schedule: The run's schedule.
        total_timesteps: The budget T that the schedule's fractions refer to.
        design_start: The step at which the design phase began (None: not yet).
    """

    schedule: Schedule
    total_timesteps: int
    design_start: int | None = None

    def __post_init__(self) -> None:
        self._shifted: tuple[int | None, Schedule] | None = None  # (design_start, its schedule)

    @property
    def effective(self) -> Schedule:
        """The schedule of phase changes by the step count: the schedule itself, or for a gated
        one, shifted by the delay of the design phase's start (while the gate is closed, as if
        it opened at the deadline)."""
        s = self.schedule
        if s.gate is None:
            return s
        start = self.design_start
        if self._shifted is None or self._shifted[0] != start:
            # Made once per start (phase() reads it at every step), not at every call.
            delay = (s.deadline if start is None else start / self.total_timesteps) - s.warmup
            self._shifted = (start, s.shifted(max(0.0, delay)))
        return self._shifted[1]

    def phase(self, t: int) -> str:
        """``"warmup"``, ``"design"`` or ``"finetune"`` at step ``t`` (a closed gate keeps the
        warm-up)."""
        if self.schedule.gate is not None and self.design_start is None:
            return "warmup"
        return self.effective.phase(t, self.total_timesteps)

    def start_reason(self, t: int, gate_value: float | None) -> str | None:
        """Why the design phase begins at step ``t`` (``"clock"``, ``"gate"``, ``"deadline"``),
        or None while it does not: before the warm-up's end, or while the gate is closed."""
        s = self.schedule
        if t < s.warmup * self.total_timesteps:
            return None
        if s.gate is None:
            return "clock"
        if gate_value is not None and gate_value >= s.gate_level:
            return "gate"
        if t >= s.deadline * self.total_timesteps:
            return "deadline"
        return None

    def interval(self, t: float) -> tuple[int, float, float]:
        """``(index, start, end)`` of the interval between phase changes (end of warm-up, each
        pruning, start of fine-tuning) that holds step ``t``."""
        s, total = self.effective, self.total_timesteps
        bounds = [f * total for f in (s.warmup, *s.prune_at, 1.0 - s.finetune)]
        k = max(0, sum(b <= t for b in bounds) - 1)
        return k, bounds[k], bounds[min(k + 1, len(bounds) - 1)]
