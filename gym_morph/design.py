"""Design spaces: the named, bounded, physical parameters of a robot body.

A design is a first-class value. :class:`DesignSpace` is the one place that knows a robot's
parameter names, units, default values and bounds, and the mapping to and from the normalized
cube ``[-1, 1]^d`` in which optimizers work (``u = 2 (p - low) / (high - low) - 1``, so that with
bounds of 0.5x and 1.5x the default, ``p = default * (1 + 0.5 u)`` and the default is ``u = 0``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: What the design API accepts: an array-like in physical units, or a mapping name -> value.
DesignLike = Union[ArrayLike, Mapping[str, float]]

# Relative slack for the bounds check, so that a design that went through
# ``denormalize(normalize(x))`` or a JSON round trip is still inside its bounds.
_BOUND_RTOL = 1e-9


def _frozen(values: ArrayLike) -> NDArray[np.float64]:
    array = np.array(values, dtype=np.float64)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class DesignSpace:
    """An immutable box of named physical design parameters.

    Args:
        names: Parameter names, e.g. ``("torso_length", "torso_radius", ...)``.
        default: Default value of each parameter, in physical units.
        low: Lower bound of each parameter.
        high: Upper bound of each parameter.
        units: Unit of each parameter (``"m"`` for every parameter of the shipped robots).
    """

    names: tuple[str, ...]
    default: NDArray[np.float64]
    low: NDArray[np.float64]
    high: NDArray[np.float64]
    units: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        names = tuple(str(n) for n in self.names)
        object.__setattr__(self, "names", names)
        for attr in ("default", "low", "high"):
            object.__setattr__(self, attr, _frozen(getattr(self, attr)))
        units = tuple(self.units) if self.units else ("m",) * len(names)
        object.__setattr__(self, "units", units)
        shapes = {attr: getattr(self, attr).shape for attr in ("default", "low", "high")}
        if any(shape != (len(names),) for shape in shapes.values()) or len(units) != len(names):
            raise ValueError(
                f"DesignSpace needs one default, low, high and unit per name; got "
                f"{len(names)} names, shapes {shapes} and {len(units)} units"
            )
        if len(set(names)) != len(names):
            raise ValueError(f"DesignSpace names must be unique, got {names}")
        if not np.all(self.low < self.high):
            raise ValueError("DesignSpace needs low < high for every parameter")
        if not np.all((self.low <= self.default) & (self.default <= self.high)):
            raise ValueError("DesignSpace default must lie within [low, high]")
        object.__setattr__(self, "_index", {n: i for i, n in enumerate(names)})
        slack = _BOUND_RTOL * (self.high - self.low)
        object.__setattr__(self, "_lo_ok", self.low - slack)
        object.__setattr__(self, "_hi_ok", self.high + slack)
        object.__setattr__(self, "_span", self.high - self.low)

    @classmethod
    def scaled(
        cls,
        names: Sequence[str],
        default: ArrayLike,
        low_scale: float = 0.5,
        high_scale: float = 1.5,
    ) -> DesignSpace:
        """A space whose bounds are fixed multiples of the default (0.5x to 1.5x, as the paper)."""
        default = np.asarray(default, dtype=np.float64)
        return cls(tuple(names), default, default * low_scale, default * high_scale)

    @property
    def dim(self) -> int:
        """Number of design parameters."""
        return len(self.names)

    def index(self, name: str) -> int:
        """Position of parameter ``name`` in the design vector."""
        try:
            return self._index[name]  # type: ignore[attr-defined]
        except KeyError:
            raise KeyError(f"unknown design parameter {name!r}; valid names: {list(self.names)}")

    def normalize(self, x: ArrayLike) -> NDArray[np.float64]:
        """Map physical values to the normalized cube (bounds map to -1 and +1)."""
        x = np.asarray(x, dtype=np.float64)
        return 2.0 * (x - self.low) / (self.high - self.low) - 1.0

    def denormalize(self, u: ArrayLike) -> NDArray[np.float64]:
        """Map normalized values back to physical units (the inverse of :meth:`normalize`)."""
        u = np.asarray(u, dtype=np.float64)
        return self.low + (u + 1.0) * 0.5 * (self.high - self.low)

    def from_unit(self, u: ArrayLike) -> NDArray[np.float64]:
        """The design of a normalized point: ``u`` clipped to [-1, 1], then denormalized.

        Optimizers work in the unbounded normalized space (a Gaussian sample may leave the
        cube); the robot gets the nearest design within the bounds.
        """
        return self.denormalize(np.clip(u, -1.0, 1.0))

    @property
    def unit_scale(self) -> NDArray[np.float64]:
        """Physical units per normalized unit, ``(high - low) / 2``.

        A standard deviation in the normalized space times this is one in physical units.
        """
        return self._span / 2.0  # type: ignore[attr-defined]

    def sample(self, rng: np.random.Generator) -> NDArray[np.float64]:
        """A design drawn uniformly within the bounds."""
        return self.low + self._span * rng.random(self.dim)  # type: ignore[attr-defined]

    def contains(self, x: ArrayLike) -> bool:
        """Whether ``x`` is a finite design of the right length within the bounds."""
        try:
            self.validate(x)
        except (ValueError, TypeError, KeyError):
            return False
        return True

    def validate(self, x: DesignLike) -> NDArray[np.float64]:
        """Check a design and return it as a fresh float64 array in physical units.

        Args:
            x: An array-like of length :attr:`dim`, or a mapping from parameter name to value.
                A mapping may name a subset of the parameters; the others keep their default.

        Raises:
            ValueError: If the length is wrong, a value is NaN or infinite, or a value lies
                outside its bounds (the message names the parameter, its value and bounds).
            KeyError: If a mapping holds names that are not parameters of this space.
        """
        if type(x) is np.ndarray and x.shape == (self.dim,) and x.dtype == np.float64:
            # The hot path (a sampler's output at every reset): one comparison finds NaN and
            # out-of-bounds values alike; the slow path below then explains.
            if np.all((x >= self._lo_ok) & (x <= self._hi_ok)):  # type: ignore[attr-defined]
                return np.minimum(np.maximum(x, self.low), self.high)
        if isinstance(x, Mapping):
            unknown = [k for k in x if k not in self._index]  # type: ignore[attr-defined]
            if unknown:
                raise KeyError(
                    f"unknown design parameter(s) {unknown}; valid names: {list(self.names)}"
                )
            array = self.default.copy()
            for name, value in x.items():
                array[self.index(name)] = value
        else:
            try:
                array = np.array(x, dtype=np.float64)
            except (TypeError, ValueError) as err:
                raise TypeError(
                    f"a design must be an array of {self.dim} numbers or a dict name -> value, "
                    f"got {type(x).__name__}: {err}"
                ) from None
        if array.shape != (self.dim,):
            raise ValueError(
                f"a design of this space has {self.dim} values ({', '.join(self.names)}); "
                f"got shape {array.shape}"
            )
        bad = ~np.isfinite(array)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(f"{self.names[i]}={array[i]} is not a finite number")
        outside = (array < self._lo_ok) | (array > self._hi_ok)  # type: ignore[attr-defined]
        if outside.any():
            msgs = [
                f"{self.names[i]}={array[i]:.6g} is outside [{self.low[i]:.6g}, {self.high[i]:.6g}]"
                for i in np.flatnonzero(outside)
            ]
            raise ValueError("; ".join(msgs) + " (design bounds of this space)")
        return np.clip(array, self.low, self.high)

    def as_dict(self, x: ArrayLike) -> dict[str, float]:
        """The design as a plain ``{name: value}`` dict (JSON-ready)."""
        x = np.asarray(x, dtype=np.float64)
        if x.shape != (self.dim,):
            raise ValueError(f"expected {self.dim} values, got shape {x.shape}")
        return {name: float(v) for name, v in zip(self.names, x)}

    def table(self) -> str:
        """A markdown table of the parameters: name, unit, default and bounds."""
        rows = ["| name | unit | default | low | high |", "|---|---|---|---|---|"]
        for i, name in enumerate(self.names):
            rows.append(
                f"| `{name}` | {self.units[i]} | {self.default[i]:.4g} | "
                f"{self.low[i]:.4g} | {self.high[i]:.4g} |"
            )
        return "\n".join(rows)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, DesignSpace):
            return NotImplemented
        return (
            self.names == other.names
            and self.units == other.units
            and all(
                np.array_equal(getattr(self, a), getattr(other, a))
                for a in ("default", "low", "high")
            )
        )

    def __hash__(self) -> int:
        return hash((self.names, self.default.tobytes(), self.low.tobytes(), self.high.tobytes()))

    def __repr__(self) -> str:
        return f"DesignSpace(dim={self.dim}, names={self.names})"

    def __reduce__(self):
        return (DesignSpace, (self.names, self.default, self.low, self.high, self.units))


class UniformDesignSampler:
    """A picklable design sampler that draws uniformly within a space's bounds.

    Install it in an env (``env.unwrapped.set_design_sampler(UniformDesignSampler(space))``) to
    get a new random body at every reset; the random-sampling baseline and tests use it.
    """

    def __init__(self, space: DesignSpace) -> None:
        self.space = space

    def __call__(self, rng: np.random.Generator) -> NDArray[np.float64]:
        return self.space.sample(rng)

    def __repr__(self) -> str:
        return f"UniformDesignSampler({self.space!r})"
