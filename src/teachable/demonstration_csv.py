"""Demonstrations in CSV files: one row per recorded sample (the format is described in
:mod:`teachable.io`)."""

from __future__ import annotations

import csv
import os
import re
from pathlib import Path

import numpy as np

from .pose_io import ORIENTATION_STD_COLUMNS, POSE_COLUMNS, check_pose_rows, space_of_columns
from .raw_demonstration import RawDemonstration, check_collection, readable_file

__all__ = ["load_demonstrations_csv", "save_demonstrations_csv"]

_X = re.compile(r"x(\d+)")
_C = re.compile(r"c(\d+)")

#: Columns of a named-column CSV (e.g. ``teachable export``'s) that are not trajectory dims.
_NOT_DIMS = ("demo", "t", "time", "step", "phase", "uncertainty")


def _numbered(header: list[str], pattern: re.Pattern, prefix: str, path) -> list[int]:
    found = {int(m.group(1)): i for i, name in enumerate(header)
             if (m := pattern.fullmatch(name))}
    if sorted(found) != list(range(len(found))):
        raise ValueError(f"Expected columns {prefix}0 .. {prefix}{len(found) - 1} in {path}, got "
                         f"{[f'{prefix}{k}' for k in sorted(found)]}")
    return [found[k] for k in range(len(found))]


def _is_std(name: str, header: list[str]) -> bool:
    """A standard deviation column: ``std_<dim>`` of a dimension present, or a pose's
    orientation ``std_rx, std_ry, std_rz`` (:mod:`teachable.pose_io`)."""
    if name.startswith("std_") and name[4:] in header:
        return True
    return name in ORIENTATION_STD_COLUMNS and set(POSE_COLUMNS[3:]) <= set(header)


def _named_columns(header: list[str], c_columns: list[int]) -> list[int]:
    """The trajectory columns of a CSV that names them as its data do (``px, py, pz``...):
    every column but ``demo, t | time, step, phase, uncertainty``, ``c0..`` and the standard
    deviations (:func:`_is_std`)."""
    return [i for i, name in enumerate(header)
            if name and name not in _NOT_DIMS and i not in c_columns
            and not _is_std(name, header)]


def load_demonstrations_csv(path: str | os.PathLike) -> list[RawDemonstration]:
    """Read demonstrations from a CSV file (columns ``demo, [t,] x0.., [c0..]``, or named
    dimensions; see :mod:`teachable.io`).

    Columns named ``px, py, pz, qw, qx, qy, qz [, gripper]`` are a pose: every quaternion must
    be finite and of unit norm (to 1 %), either sign, or the error names its line.

    Returns
    -------
    demonstrations : list of RawDemonstration
        In the order of the file; ``context`` is None when there are no ``c`` columns.
    """
    path = readable_file(path)
    with path.open(newline="", encoding="utf-8-sig") as handle:
        reader = csv.reader(handle)
        try:
            return _read_csv_rows(reader, path)
        except csv.Error as error:
            raise ValueError(f"Expected a CSV file of demonstrations, got {path}, which the "
                             f"CSV reader refuses on line {reader.line_num}: {error}") from None
        except UnicodeDecodeError:
            raise ValueError(_not_utf8(path)) from None


def _not_utf8(path: Path) -> str:
    """What a CSV file that is not UTF-8 is refused with: where its first such byte is."""
    data = path.read_bytes()
    try:
        data.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        line = data.count(b"\n", 0, error.start) + 1
        where = f"byte {error.start} (line {line}), {data[error.start:error.start + 1]!r},"
    else:  # pragma: no cover - the file changed while it was read
        where = "a byte"
    return (f"Expected a UTF-8 text file of demonstrations, got {path}, whose {where} is not "
            f"UTF-8: save it as UTF-8 (e.g. a spreadsheet's 'CSV UTF-8')")


def _csv_columns(header: list[str], path: Path):
    """The ``demo`` column's position (None: one demonstration named after the file), the
    time column's (None if absent), the trajectory and the ``c`` columns', and the dimension
    names (None for ``x0..``), of a CSV header row."""
    x_columns = _numbered(header, _X, "x", path)
    c_columns = _numbered(header, _C, "c", path)
    named = [] if x_columns else _named_columns(header, c_columns)
    if "demo" not in header and not named:
        raise ValueError(f"Expected a header row with a 'demo' column in {path}, got "
                         f"{header}")
    if not x_columns and not named:
        raise ValueError(f"Expected trajectory columns x0 .. x{{D-1}} (or named ones, e.g. "
                         f"px, py, pz) in {path}, got {header}")
    known = ({"demo", "t", ""} | {header[i] for i in x_columns + c_columns} if x_columns
             else set(header))
    unknown = [name for name in header if name not in known]
    named_columns = [name for name in header if name]
    if unknown or len(set(named_columns)) != len(named_columns):
        raise ValueError(f"Expected only the columns demo, t, x0.., c0.. in {path}, got "
                         f"unknown or repeated columns {unknown or header}")
    dim_names = tuple(header[i] for i in named) if named else None
    time_name = "t" if "t" in header or not named else "time"
    t_column = header.index(time_name) if time_name in header else None
    demo_column = header.index("demo") if "demo" in header else None
    return demo_column, t_column, x_columns or named, c_columns, dim_names


class _Rows:
    """The rows of one CSV file, read into groups of one demonstration each."""

    def __init__(self, header: list[str], path: Path) -> None:
        self.header, self.path = header, path
        (self.demo_column, self.t_column, self.x_columns, self.c_columns,
         self.dim_names) = _csv_columns(header, path)
        #: Columns without a name: they must hold no value (e.g. a trailing comma).
        self.unnamed = [i for i, name in enumerate(header) if not name]
        self.groups: dict[str, dict] = {}
        self.current: str | None = None

    def number(self, row: list[str], column: int, line: int) -> float:
        try:
            return float(row[column])
        except ValueError:
            raise ValueError(f"Expected a number in column {self.header[column]!r} on line "
                             f"{line} of {self.path}, got {row[column]!r}") from None

    def add(self, row: list[str], line: int) -> None:
        """One sample of the file, on ``line``."""
        if len(row) != len(self.header):
            raise ValueError(f"Expected {len(self.header)} values on line {line} of "
                             f"{self.path}, got {len(row)}")
        for column in self.unnamed:
            if row[column].strip():
                raise ValueError(f"Expected a name in the header row for column {column + 1} "
                                 f"of {self.path}, which holds values (e.g. {row[column]!r} "
                                 f"on line {line}), got an empty name: name the column or "
                                 f"remove it")
        label = self.path.stem if self.demo_column is None else row[self.demo_column].strip()
        if label != self.current and label in self.groups:
            raise ValueError(f"Expected the rows of demo {label!r} to be contiguous in "
                             f"{self.path}, but it appears again on line {line}")
        self.current = label
        group = self.groups.setdefault(label, {"x": [], "t": [], "c": None, "lines": []})
        group["lines"].append(line)
        group["x"].append([self.number(row, i, line) for i in self.x_columns])
        if self.t_column is not None:
            group["t"].append(self.number(row, self.t_column, line))
        if self.c_columns:
            context = [self.number(row, i, line) for i in self.c_columns]
            if group["c"] is None:
                group["c"] = context
            elif context != group["c"]:
                raise ValueError(f"Expected the same context on every row of demo "
                                 f"{label!r} in {self.path}, got {context} on line {line} "
                                 f"after {group['c']}")

    def demonstration(self, label: str, group: dict) -> RawDemonstration:
        trajectory = np.array(group["x"])
        if space_of_columns(self.dim_names) is not None:
            check_pose_rows(trajectory, lambda i: f"line {group['lines'][i]} of {self.path} "
                                                  f"(demo {label!r})")
        try:
            return RawDemonstration(
                trajectory=trajectory, label=label,
                context=None if group["c"] is None else np.array(group["c"]),
                times=np.array(group["t"]) if self.t_column is not None else None,
                dim_names=self.dim_names)
        except ValueError as error:
            raise ValueError(f"demo {label!r} (from line {group['lines'][0]} of "
                             f"{self.path}): {error}") from None


def _read_csv_rows(reader, path: Path) -> list[RawDemonstration]:
    """The demonstrations of a CSV file's rows (see :func:`load_demonstrations_csv`)."""
    rows = _Rows([name.strip() for name in next(reader, [])], path)
    for line, row in enumerate(reader, start=2):
        if row and any(cell.strip() for cell in row):
            rows.add(row, line)
    if not rows.groups:
        raise ValueError(f"Expected at least one demonstration in {path}, got none")
    return [rows.demonstration(label, group) for label, group in rows.groups.items()]


def _writable_names(demonstrations: list[RawDemonstration]) -> tuple[str, ...] | None:
    """The dimension names every demonstration shares, if the named-column format can hold
    them (none a reserved column, an ``x<i>``/``c<i>`` or a ``std_`` name), else None."""
    names = {d.dim_names for d in demonstrations}
    if len(names) != 1 or (shared := names.pop()) is None:
        return None
    if any(name in _NOT_DIMS or _X.fullmatch(name) or _C.fullmatch(name)
           or name.startswith("std_") or name != name.strip() for name in shared):
        return None
    return shared


def save_demonstrations_csv(demonstrations, path: str | os.PathLike) -> Path:
    """Write demonstrations in the CSV format :func:`load_demonstrations_csv` reads.

    All must have the same number of dimensions, and all or none a context / time stamps.
    Labels default to the position in the list. Dimensions that every demonstration names
    alike (``dim_names``, e.g. a pose's ``px .. qz``) are written under their names, else as
    ``x0 ..``.

    Raises
    ------
    ValueError
        If two demonstrations would get the same label in the file (equal labels, labels
        equal but for leading or trailing spaces, which the reader strips, or a label equal
        to another's default, its position): the file keeps one demonstration per label, so
        they would read back as one. Nothing is written then.
    """
    demonstrations = check_collection(demonstrations)
    labels = _distinct_labels(demonstrations)
    n_dims = demonstrations[0].n_dims
    with_times = demonstrations[0].times is not None
    n_context = None if demonstrations[0].context is None else demonstrations[0].context.size
    names = _writable_names(demonstrations) or tuple(f"x{d}" for d in range(n_dims))
    header = (["demo"] + (["t"] if with_times else []) + list(names)
              + [f"c{k}" for k in range(n_context or 0)])
    path = Path(path)
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        for demo, label in zip(demonstrations, labels, strict=True):
            context = [] if demo.context is None else [repr(float(v)) for v in demo.context]
            for step in range(demo.n_samples):
                writer.writerow([label] + ([repr(float(demo.times[step]))] if with_times else [])
                                + [repr(float(v)) for v in demo.trajectory[step]] + context)
    return path


def _distinct_labels(demonstrations: list[RawDemonstration]) -> list[str]:
    """The label each demonstration gets in a CSV file (its own, stripped as the reader strips
    it, else its position), or a ValueError if two would be the same."""
    labels = [demo.label.strip() or str(index) for index, demo in enumerate(demonstrations)]
    first: dict[str, int] = {}
    for index, label in enumerate(labels):
        if label in first:
            raise ValueError(f"Expected a distinct label for every demonstration (a CSV file "
                             f"groups its rows by label), got {label!r} for demonstrations "
                             f"{first[label]} ({demonstrations[first[label]].label!r}) and "
                             f"{index} ({demonstrations[index].label!r}): relabel them, or "
                             f"write an .npz file, which keeps them apart")
        first[label] = index
    return labels
