"""The task: which rows of the spatial Jacobian ``[v; omega]`` (world frame) the end effector
must follow. Named tasks are ``pose`` (6 rows), ``position`` (3) and ``planar-xy`` (2); any
strictly increasing list of rows of ``(x, y, z, rx, ry, rz)`` is a task too."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from ftcontrol.errors import InputError

__all__ = ["TASK_ROW_NAMES", "Task"]

TASK_ROW_NAMES: tuple[str, ...] = ("x", "y", "z", "rx", "ry", "rz")
"""Names of the six spatial rows: linear x, y, z, angular x, y, z (world frame)."""

_NAMED_TASKS: dict[str, tuple[int, ...]] = {
    "pose": (0, 1, 2, 3, 4, 5),
    "position": (0, 1, 2),
    "planar-xy": (0, 1),
}


@dataclass(frozen=True)
class Task:
    """Which rows of the spatial Jacobian ``[v; omega]`` the task constrains.

    Attributes:
        name: ``"pose"`` (6 rows), ``"position"`` (3), ``"planar-xy"`` (2) or ``"rows"``.
        rows: indices into ``(x, y, z, rx, ry, rz)``, strictly increasing.
    """

    name: str
    rows: tuple[int, ...]

    def __post_init__(self) -> None:
        if not self.rows:
            raise InputError("a task needs at least one row", field="task")
        if any(not 0 <= r < 6 for r in self.rows) or list(self.rows) != sorted(set(self.rows)):
            raise InputError(f"task rows must be distinct indices in 0..5, got {list(self.rows)}", field="task")

    @classmethod
    def parse(cls, spec: str | Sequence[int | str] | Task) -> Task:
        """Build a task from ``"pose"``, ``"position"``, ``"planar-xy"``, a comma list of row
        names or indices (``"x,y,rz"``, ``"0,1,5"``) or a sequence of them."""
        if isinstance(spec, Task):
            return spec
        if isinstance(spec, str):
            key = spec.strip().lower()
            if key in _NAMED_TASKS:
                return cls(key, _NAMED_TASKS[key])
            items: list[int | str] = [t.strip() for t in key.split(",") if t.strip()]
        else:
            items = list(spec)
        rows: list[int] = []
        for it in items:
            if isinstance(it, str) and it in TASK_ROW_NAMES:
                rows.append(TASK_ROW_NAMES.index(it))
            else:
                try:
                    rows.append(int(it))
                except (TypeError, ValueError):
                    raise InputError(
                        f"unknown task {spec!r}: use pose, position, planar-xy or a list of rows from "
                        f"{', '.join(TASK_ROW_NAMES)} (or 0..5)",
                        field="task",
                    ) from None
        rows_t = tuple(sorted(set(rows)))
        if len(rows_t) != len(rows):
            raise InputError(f"task rows repeat: {items}", field="task")
        for name, r in _NAMED_TASKS.items():
            if r == rows_t:
                return cls(name, r)
        return cls("rows", rows_t)

    @property
    def m(self) -> int:
        """Task dimension (number of rows)."""
        return len(self.rows)

    @property
    def linear_rows(self) -> tuple[int, ...]:
        """Positions (within the task) of the linear rows."""
        return tuple(i for i, r in enumerate(self.rows) if r < 3)

    @property
    def angular_rows(self) -> tuple[int, ...]:
        """Positions (within the task) of the angular rows."""
        return tuple(i for i, r in enumerate(self.rows) if r >= 3)

    @property
    def has_orientation(self) -> bool:
        """Whether the task constrains any angular velocity component."""
        return bool(self.angular_rows)

    def __str__(self) -> str:
        if self.name != "rows":
            return self.name
        return ",".join(TASK_ROW_NAMES[r] for r in self.rows)
