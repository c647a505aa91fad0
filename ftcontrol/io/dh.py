"""Build a MuJoCo (MJCF) serial arm from a Denavit-Hartenberg table.

Two conventions are supported (units: metres and radians; revolute joints only):

* **standard** (distal) DH: the transform from frame ``i-1`` to frame ``i`` is
  ``T_i = Rz(theta_i + q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``;
* **modified** (proximal, Craig) DH: ``T_i = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i + q_i) Tz(d_i)``,
  where row ``i`` of the table stores ``a_{i-1}`` and ``alpha_{i-1}``, i.e. each row's
  ``a`` and ``alpha`` apply *before* its joint.

``theta`` is the joint offset: at ``q = 0`` the arm is in the configuration the table
describes. In the generated MJCF every hinge rotates about its body's local ``z`` axis;
the offset ``theta`` is folded into the body orientation (``quat``), so MuJoCo's joint
angle equals ``q`` exactly.

The end-effector site ``ee`` is at the origin of the last frame: for standard DH after
the last row's full transform, for modified DH after the last row's ``Rz Tz`` (a tool or
flange offset beyond that would need a further, fixed, row, which these tables cannot
express).

Accuracy: the generated model reproduces the DH chain to rounding error, except that
MuJoCo's compiler treats a body or site offset smaller than about 1e-6 (metres, or the
equivalent rotation) as no offset at all; entries that small give errors below ~1e-6 m.
Link offsets shorter than 1e-6 m get no capsule.

Example table (CSV, header required, any column order, extra columns ignored, blank
lines and ``#`` comments ignored)::

    # KUKA LBR iiwa 14, standard DH
    a,d,alpha,theta
    0,0.36,-1.5707963267948966,0
    ...
"""

from __future__ import annotations

import csv
import math
import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
from numpy.typing import NDArray

from ftcontrol.errors import DHTableError, ModelError

__all__ = [
    "DHRow",
    "DHTable",
    "read_dh_table",
    "dh_transform",
    "dh_forward",
    "dh_to_mjcf",
    "write_dh_model",
]

REQUIRED_COLUMNS: tuple[str, ...] = ("a", "d", "alpha", "theta")

#: Defaults of the generated model (see :func:`dh_to_mjcf`).
DEFAULT_VELOCITY_LIMIT = 2.0  # rad/s
_ARMATURE = 0.1  # kg m^2
_DAMPING = 0.5  # N m s / rad
_KP = 1000.0  # N m / rad
_MASS_PER_METRE = 4.0  # kg / m
_MIN_MASS = 0.1  # kg
_GRAVITY = 9.81


@dataclass(frozen=True, slots=True)
class DHRow:
    """One row of a DH table (one revolute joint).

    Attributes:
        a: link length in metres (standard: along x_i; modified: a_{i-1} along x_{i-1}).
        d: link offset in metres along the joint axis z.
        alpha: link twist in radians (standard: about x_i; modified: alpha_{i-1}).
        theta: joint angle offset in radians; the joint angle is ``theta + q``.
    """

    a: float
    d: float
    alpha: float
    theta: float = 0.0


@dataclass(frozen=True, slots=True)
class DHTable:
    """A DH table: its rows (base to tip) and its convention.

    Attributes:
        rows: the rows, one per revolute joint, base first.
        modified: ``True`` for modified (proximal, Craig) DH, ``False`` for standard DH.
    """

    rows: tuple[DHRow, ...]
    modified: bool = False


def _parse_number(text: str, *, source: str, line: int, column: str) -> float:
    field = f"line {line}, column '{column}'"
    stripped = text.strip()
    try:
        value = float(stripped)
    except ValueError:
        raise DHTableError(f"not a number: {text!r}", source=source, field=field) from None
    if not math.isfinite(value):
        raise DHTableError(f"not a finite number: {text!r}", source=source, field=field)
    return value


def read_dh_table(path: str | Path) -> list[DHRow]:
    """Read a DH table from a CSV file.

    The first non-blank, non-comment line is the header; it must contain the columns
    ``a``, ``d``, ``alpha`` and ``theta`` (case-insensitive, any order, extra columns
    ignored). Lines that are blank or start with ``#`` are ignored.

    Args:
        path: the CSV file.

    Returns:
        The rows, base first.

    Raises:
        DHTableError: the file is missing or unreadable, has no header or no rows, lacks a
            column, or holds a value that is not a finite number (the message names the
            file, the line and the column).
    """
    source = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise DHTableError("file not found", source=source) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DHTableError(f"cannot read file: {exc}", source=source) from None

    numbered = [
        (lineno, line)
        for lineno, line in enumerate(text.splitlines(), start=1)
        if line.strip() and not line.lstrip().startswith("#")
    ]
    if not numbered:
        raise DHTableError("empty table: no header and no rows", source=source)

    header_line, header_text = numbered[0]
    header = [h.strip().lower() for h in next(csv.reader([header_text]))]
    index: dict[str, int] = {}
    for col in REQUIRED_COLUMNS:
        if col not in header:
            raise DHTableError(
                f"missing column '{col}' (header has: {', '.join(header)})",
                source=source,
                field=f"line {header_line}",
            )
        index[col] = header.index(col)

    rows: list[DHRow] = []
    for lineno, line in numbered[1:]:
        cells = next(csv.reader([line]))
        values: dict[str, float] = {}
        for col in REQUIRED_COLUMNS:
            i = index[col]
            if i >= len(cells) or not cells[i].strip():
                raise DHTableError(
                    "missing value", source=source, field=f"line {lineno}, column '{col}'"
                )
            values[col] = _parse_number(cells[i], source=source, line=lineno, column=col)
        rows.append(DHRow(**values))
    if not rows:
        raise DHTableError("no rows after the header", source=source)
    return rows


# --------------------------------------------------------------------------- kinematics


def _rx(t: float) -> NDArray[np.float64]:
    c, s = math.cos(t), math.sin(t)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]], dtype=float)


def _rz(t: float) -> NDArray[np.float64]:
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], dtype=float)


def _trans(x: float, y: float, z: float) -> NDArray[np.float64]:
    t = np.eye(4)
    t[:3, 3] = (x, y, z)
    return t


def dh_transform(row: DHRow, q: float = 0.0, *, modified: bool = False) -> NDArray[np.float64]:
    """The 4x4 homogeneous transform of one DH row at joint angle ``q`` (radians)."""
    if modified:
        return _rx(row.alpha) @ _trans(row.a, 0, 0) @ _rz(row.theta + q) @ _trans(0, 0, row.d)
    return _rz(row.theta + q) @ _trans(0, 0, row.d) @ _trans(row.a, 0, 0) @ _rx(row.alpha)


def dh_forward(
    rows: Sequence[DHRow], q: Sequence[float] | NDArray[np.float64] | None = None, *, modified: bool = False
) -> NDArray[np.float64]:
    """Base-to-``ee`` 4x4 transform of a DH chain at joint angles ``q`` (default zeros)."""
    qs = np.zeros(len(rows)) if q is None else np.asarray(q, dtype=float)
    if qs.shape != (len(rows),):
        raise ValueError(f"q must have length {len(rows)}, got shape {qs.shape}")
    t = np.eye(4)
    for row, qi in zip(rows, qs, strict=True):
        t = t @ dh_transform(row, float(qi), modified=modified)
    return t


# --------------------------------------------------------------------------- MJCF


def _qmul(p: tuple[float, float, float, float], q: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
    w1, x1, y1, z1 = p
    w2, x2, y2, z2 = q
    return (
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    )


def _quat_rx(t: float) -> tuple[float, float, float, float]:
    return (math.cos(t / 2), math.sin(t / 2), 0.0, 0.0)


def _quat_rz(t: float) -> tuple[float, float, float, float]:
    return (math.cos(t / 2), 0.0, 0.0, math.sin(t / 2))


def _fmt(*xs: float) -> str:
    """Shortest round-trip decimal text of each number (no ``-0``)."""
    return " ".join(repr(float(x) + 0.0) for x in xs)


@dataclass(frozen=True, slots=True)
class _Link:
    """Geometry of the body of joint i, in that body's frame."""

    pos: tuple[float, float, float]  # body origin in the parent body frame
    quat: tuple[float, float, float, float]  # body orientation in the parent body frame
    points: tuple[tuple[float, float, float], ...]  # polyline of the link, body frame


def _links(rows: Sequence[DHRow], modified: bool) -> tuple[list[_Link], tuple[tuple[float, float, float], tuple[float, float, float, float]]]:
    """Body placements and link polylines; also the ``ee`` site placement in the last body."""
    links: list[_Link] = []
    n = len(rows)
    if not modified:
        # Body i frame = frame i-1 rotated by Rz(theta_i); hinge z gives Rz(theta_i + q_i).
        # Its child sits at Tz(d_i) Tx(a_i), rotated by Rx(alpha_i) Rz(theta_{i+1}).
        for i, row in enumerate(rows):
            if i == 0:
                pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
                quat = _quat_rz(row.theta)
            else:
                prev = rows[i - 1]
                pos = (prev.a, 0.0, prev.d)
                quat = _qmul(_quat_rx(prev.alpha), _quat_rz(row.theta))
            points = ((0.0, 0.0, 0.0), (0.0, 0.0, row.d), (row.a, 0.0, row.d))
            links.append(_Link(pos, quat, points))
        last = rows[-1]
        site = ((last.a, 0.0, last.d), _quat_rx(last.alpha))
    else:
        # Body i frame = Rx(alpha_i) Tx(a_i) Rz(theta_i) of the parent (before Tz(d_i));
        # its child sits at Tz(d_i) Tx(a_{i+1}).
        for i, row in enumerate(rows):
            if i == 0:
                pos = (row.a, 0.0, 0.0)
            else:
                pos = (row.a, 0.0, rows[i - 1].d)
            quat = _qmul(_quat_rx(row.alpha), _quat_rz(row.theta))
            a_next = rows[i + 1].a if i + 1 < n else 0.0
            points = ((0.0, 0.0, 0.0), (0.0, 0.0, row.d), (a_next, 0.0, row.d))
            links.append(_Link(pos, quat, points))
        site = ((0.0, 0.0, rows[-1].d), (1.0, 0.0, 0.0, 0.0))
    return links, site


_MIN_SEGMENT = 1e-6  # m; shorter link offsets get no capsule (MuJoCo rejects tiny fromto)


def _segments(points: Sequence[tuple[float, float, float]]) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """The polyline's segments longer than ``_MIN_SEGMENT``."""
    segs = []
    for p, q in zip(points[:-1], points[1:], strict=True):
        a, b = np.asarray(p, float), np.asarray(q, float)
        if np.linalg.norm(b - a) > _MIN_SEGMENT:
            segs.append((a, b))
    return segs


def _validate(rows: Sequence[DHRow], source: str) -> None:
    if len(rows) == 0:
        raise DHTableError("the table has no rows", source=source)
    for i, row in enumerate(rows, start=1):
        for col in REQUIRED_COLUMNS:
            v = getattr(row, col)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise DHTableError(f"not a finite number: {v!r}", source=source, field=f"row {i}, {col}")


def dh_to_mjcf(
    rows: Sequence[DHRow] | DHTable,
    *,
    modified: bool = False,
    name: str = "dh_arm",
    link_radius: float = 0.03,
) -> str:
    """MJCF text of a serial arm described by a DH table.

    The model has hinge joints ``j1..jn`` (limited to ``[-pi, pi]``, small armature and
    damping), one capsule per nonzero link offset (``d`` along z, then ``a`` along x),
    inertials with mass proportional to the link length (at least 0.1 kg), position
    actuators ``a1..an`` (``kp``, ``kv``, ``ctrlrange`` = joint range, ``forcerange``),
    a custom numeric ``velocity_limits`` (2 rad/s each), the site ``ee`` at the origin of
    the last DH frame, a ``home`` keyframe at ``q = 0``, ``timestep=0.002`` and the
    ``implicitfast`` integrator. Geoms do not collide; there is no floor (a DH arm may
    reach below its base).

    Args:
        rows: the DH rows (base first) or a :class:`DHTable`; a table's own ``modified``
            flag takes precedence over the keyword.
        modified: ``True`` for modified (Craig) DH, ``False`` for standard DH.
        name: the MJCF model name.
        link_radius: capsule radius in metres (> 0).

    Returns:
        The MJCF XML text.

    Raises:
        DHTableError: no rows, or a non-finite entry.
        ValueError: ``link_radius`` is not a positive finite number.
    """
    if isinstance(rows, DHTable):
        modified = rows.modified
        rows = rows.rows
    rows = list(rows)
    _validate(rows, source=name)
    if not (math.isfinite(link_radius) and link_radius > 0):
        raise ValueError(f"link_radius must be > 0, got {link_radius!r}")
    n = len(rows)
    r = link_radius
    links, (site_pos, site_quat) = _links(rows, modified)

    # Mass, centre of mass, inertia of each body (a rod along its polyline).
    masses: list[float] = []
    coms: list[NDArray[np.float64]] = []
    inertias: list[tuple[float, float, float]] = []
    for link in links:
        segs = _segments(link.points)
        length = sum(float(np.linalg.norm(b - a)) for a, b in segs)
        m = max(_MIN_MASS, _MASS_PER_METRE * length)
        if segs:
            com = sum(((a + b) / 2 * float(np.linalg.norm(b - a)) for a, b in segs), np.zeros(3)) / length
        else:
            com = np.zeros(3)
        # Isotropic inertia of a rod of this length and radius about its centre (the
        # transverse moment, an upper bound of the axial one): positive, and it satisfies
        # the triangle inequality trivially.
        i_t = m * (3 * r * r + max(length, 2 * r) ** 2) / 12
        masses.append(m)
        coms.append(np.asarray(com, dtype=float))
        inertias.append((i_t, i_t, i_t))

    # Upper bounds (over configurations) of the inertia and gravity torque about each joint:
    # the distance of a downstream centre of mass to the joint is at most the summed body
    # offsets up to its body plus its offset within the body (triangle inequality).
    # kv gives a damping ratio of 0.8 at that inertia; forcerange is twice the torque bound
    # (at least 10 N m).
    placement = [float(np.linalg.norm(link.pos)) for link in links]
    kvs: list[float] = []
    forces: list[float] = []
    for i in range(n):
        inertia = _ARMATURE
        torque = 0.0
        reach = 0.0  # bound on the distance from joint i to the origin of body k
        for k in range(i, n):
            if k > i:
                reach += placement[k]
            dist = reach + float(np.linalg.norm(coms[k]))
            inertia += masses[k] * dist * dist + inertias[k][0]
            torque += masses[k] * _GRAVITY * dist
        kvs.append(2.0 * 0.8 * math.sqrt(_KP * inertia))
        forces.append(max(10.0, 2.0 * torque))

    out: list[str] = [
        f"<mujoco model={quoteattr(name)}>",
        f"  <!-- Generated by ftcontrol.io.dh from a {'modified (Craig)' if modified else 'standard'} "
        f"DH table with {n} revolute joints. Units: metres, radians. -->",
        '  <compiler angle="radian" autolimits="true"/>',
        '  <option timestep="0.002" integrator="implicitfast"/>',
        "  <default>",
        f'    <joint type="hinge" axis="0 0 1" limited="true" range="{_fmt(-math.pi, math.pi)}" '
        f'armature="{_ARMATURE}" damping="{_DAMPING}"/>',
        '    <geom contype="0" conaffinity="0" rgba="0.85 0.45 0.1 1"/>',
        "  </default>",
        "  <custom>",
        f'    <numeric name="velocity_limits" size="{n}" data="{_fmt(*([DEFAULT_VELOCITY_LIMIT] * n))}"/>',
        "  </custom>",
        "  <worldbody>",
        '    <light name="top" pos="0 0 3" dir="0 0 -1" directional="true"/>',
        f'    <geom name="base" type="cylinder" size="{_fmt(2 * r, r)}" rgba="0.3 0.3 0.3 1"/>',
    ]
    indent = "    "
    for i, link in enumerate(links):
        j = i + 1
        ixx, iyy, izz = inertias[i]
        out.append(f'{indent}<body name="link{j}" pos="{_fmt(*link.pos)}" quat="{_fmt(*link.quat)}">')
        out.append(f'{indent}  <joint name="j{j}"/>')
        out.append(
            f'{indent}  <inertial pos="{_fmt(*coms[i])}" mass="{_fmt(masses[i])}" diaginertia="{_fmt(ixx, iyy, izz)}"/>'
        )
        for s, (a, b) in enumerate(_segments(link.points)):
            out.append(
                f'{indent}  <geom name="link{j}_{s}" type="capsule" fromto="{_fmt(*a, *b)}" size="{_fmt(r)}"/>'
            )
        indent += "  "
    out.append(f'{indent}<site name="ee" pos="{_fmt(*site_pos)}" quat="{_fmt(*site_quat)}" size="{_fmt(r / 2)}" rgba="1 0 0 1"/>')
    for _ in range(n):
        indent = indent[:-2]
        out.append(f"{indent}</body>")
    out.append("  </worldbody>")
    out.append("  <actuator>")
    for i in range(n):
        j = i + 1
        out.append(
            f'    <position name="a{j}" joint="j{j}" kp="{_KP}" kv="{kvs[i]:.6g}" ctrllimited="true" '
            f'ctrlrange="{_fmt(-math.pi, math.pi)}" forcelimited="true" forcerange="{_fmt(-forces[i], forces[i])}"/>'
        )
    out.append("  </actuator>")
    zeros = _fmt(*([0.0] * n))
    out.append("  <keyframe>")
    out.append(f'    <key name="home" qpos="{zeros}" ctrl="{zeros}"/>')
    out.append("  </keyframe>")
    out.append("</mujoco>")
    return "\n".join(out) + "\n"


def write_dh_model(table_path: str | Path, out_path: str | Path, *, modified: bool = False) -> Path:
    """Read a DH table, build its MJCF, check that MuJoCo compiles it, and write it.

    The XML is written to a temporary file next to ``out_path`` and renamed into place,
    so a failure leaves neither a half-written nor a temporary file behind.

    Args:
        table_path: the CSV DH table (see :func:`read_dh_table`).
        out_path: the MJCF file to write (its stem becomes the model name).
        modified: ``True`` for modified (Craig) DH.

    Returns:
        ``out_path`` as a :class:`~pathlib.Path`.

    Raises:
        DHTableError: the table is invalid.
        ModelError: MuJoCo rejects the generated model, or the file cannot be written.
    """
    import mujoco  # local import: reading tables does not need MuJoCo

    out = Path(out_path)
    rows = read_dh_table(table_path)
    xml = dh_to_mjcf(rows, modified=modified, name=out.stem or "dh_arm")
    try:
        mujoco.MjModel.from_xml_string(xml)
    except Exception as exc:  # mujoco raises ValueError; be robust to other types
        raise ModelError(f"generated model does not compile: {exc}", source=str(table_path)) from exc

    directory = out.parent if str(out.parent) else Path(".")
    tmp_name: str | None = None
    try:
        fd, tmp_name = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".tmp", dir=directory)
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(xml)
        os.replace(tmp_name, out)
        tmp_name = None
    except OSError as exc:
        raise ModelError(f"cannot write model: {exc}", source=str(out)) from exc
    finally:
        if tmp_name is not None:
            try:
                os.unlink(tmp_name)
            except OSError:
                pass
    return out
