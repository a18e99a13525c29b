"""Loading a lab's own probe recordings from disk.

The layout :func:`load_recordings` reads (a folder)::

    labels.csv        one row per probe: file,action,object,<property>,<property>,...
    properties.json   optional: {"names": [...], "low": [...], "high": [...], "units": [...]}
    probe_000.csv     t,<channel>,<channel>,...   t in seconds, one row per sample
    probe_001.npz     arrays "t" (T,), "data" (T, C) and "channels" (C,) of str

``file`` is a path relative to the folder (a ``.csv`` or ``.npz`` file); ``action`` the
probe's action name; ``object`` the id of the object probed (probes of one object share it:
perceivers never split an object between training and validation). The other columns are
the property labels, named as the property space names them: the paper's six on [0, 1]
(``hardness`` ... ``adhesiveness``) unless ``properties.json`` or the ``properties``
argument describes another space. Timestamps may be irregular: every probe is resampled to
a uniform rate (:meth:`~beliefplan.recording.HapticRecording.from_samples`), which its
``meta["resampled_from"]`` states. Channel names follow ``<source>.<sensor>.<component>``.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from beliefplan.errors import RecordingError, RecordingFileError
from beliefplan.jsonfile import read_text
from beliefplan.properties import PROPERTIES, PropertySpace, as_space
from beliefplan.recording import HapticRecording, _check_name

__all__ = ["LABELS_FILE", "PROPERTIES_FILE", "ProbeSet", "load_recordings", "save_recordings"]

#: The labels table of a recordings folder.
LABELS_FILE = "labels.csv"
#: The optional property-space description of a recordings folder.
PROPERTIES_FILE = "properties.json"
_FIXED = ("file", "action", "object")


@dataclass(frozen=True, eq=False)
class ProbeSet:
    """Labelled recordings, ready for ``perceiver.fit(probes.recordings, probes.y,
    probes.groups)``.

    Attributes
    ----------
    recordings : list of HapticRecording, length n
    y : numpy.ndarray, shape (n, d)
        Labels in ``properties``' units.
    groups : numpy.ndarray of str, shape (n,)
        The object id of each probe.
    properties : PropertySpace
    files : tuple of str, length n
        Each probe's file, relative to the folder.
    """

    recordings: list
    y: np.ndarray
    groups: np.ndarray
    properties: PropertySpace
    files: tuple

    def __len__(self) -> int:
        return len(self.recordings)


def load_recordings(path, properties: PropertySpace | None = None) -> ProbeSet:
    """Read a recordings folder (layout in the module docstring).

    Parameters
    ----------
    path : str or path-like
        The folder holding ``labels.csv``.
    properties : PropertySpace, optional
        The labels' space; default ``properties.json`` in the folder, else the paper's six
        properties on [0, 1].

    Returns
    -------
    ProbeSet

    Raises
    ------
    RecordingFileError
        Naming the file, line and column: a missing folder, labels table or probe file, a
        missing or unknown column, a cell that is not a number, a label outside its
        property's bounds, a file listed twice, one object labelled two ways, non-increasing
        timestamps, a channel named against ``<source>.<sensor>.<component>``, probes of
        one action that record different channels, an NPZ file without its arrays.
    """
    root = Path(path)
    labels = root / LABELS_FILE
    if not root.is_dir():
        raise RecordingFileError(str(root), None, "no such folder of recordings")
    if not labels.is_file():
        raise RecordingFileError(str(labels), None, f"missing: a recordings folder needs "
                                 f"{LABELS_FILE} (columns {', '.join(_FIXED)}, then one per "
                                 f"property)")
    space = _space(root, properties)
    rows = _read_labels(labels, space)
    recordings, y, groups, files = [], [], [], []
    first = {}  # action -> (file, channels) of its first probe
    for line, row in rows:
        file = root / row["file"]
        rec = _read_probe(file, row["action"], labels, line)
        seen, channels = first.setdefault(rec.action, (row["file"], rec.channels))
        if rec.channels != channels:
            # a perceiver reads one action's probes column by column: name the file now
            # rather than fail in fit without it
            diff = sorted(set(rec.channels) ^ set(channels))
            what = (f"differ in {', '.join(diff)}" if diff else "come in another order")
            raise RecordingFileError(str(file), None, f"its channels {list(rec.channels)} "
                                     f"{what} from those of {seen!r}, the first "
                                     f"{rec.action!r} probe ({list(channels)}): every probe "
                                     "of an action must record the same channels")
        recordings.append(rec)
        y.append([row[n] for n in space.names])
        groups.append(row["object"])
        files.append(row["file"])
    return ProbeSet(recordings, np.array(y, dtype=float).reshape(len(y), space.dim),
                    np.array(groups), space, tuple(files))


def save_recordings(path, recordings, y, groups, properties: PropertySpace | None = None
                    ) -> Path:
    """Write recordings as a folder that :func:`load_recordings` reads back.

    Parameters
    ----------
    path : str or path-like
        The folder; created if missing. An existing ``labels.csv`` is refused, so that no
        lab's data are overwritten.
    recordings : sequence of HapticRecording, length n
    y : array_like, shape (n, d)
        Labels in ``properties``' units.
    groups : array_like, shape (n,)
        Object ids.
    properties : PropertySpace, optional
        Written to ``properties.json`` unless it is the default space.

    Returns
    -------
    pathlib.Path
        The folder. Every probe is ``probe_NNNN.npz``: its samples at uniform timestamps
        ``arange(T) / rate``, which :func:`load_recordings` resamples (to within rounding:
        the rate it reads is the inverse of the median interval).
    """
    space = as_space(properties)
    recs = list(recordings)
    for i, r in enumerate(recs):
        if not isinstance(r, HapticRecording):
            raise RecordingError(f"recordings[{i}] is a {type(r).__name__}, not a "
                                 "HapticRecording")
    y = space.check(y, "y").reshape(-1, space.dim)
    if len(y) != len(recs):
        raise RecordingError(f"y has {len(y)} rows for {len(recs)} recordings")
    groups = np.asarray(groups).reshape(-1)
    if len(groups) != len(recs):
        raise RecordingError(f"groups has {len(groups)} entries for {len(recs)} recordings")
    root = Path(path)
    if (root / LABELS_FILE).exists():
        raise RecordingFileError(str(root / LABELS_FILE), None,
                                 "exists already; give an empty folder")
    root.mkdir(parents=True, exist_ok=True)
    if not space.is_default:
        (root / PROPERTIES_FILE).write_text(json.dumps(space.to_dict()))
    with (root / LABELS_FILE).open("w", newline="") as fh:
        out = csv.writer(fh)
        out.writerow([*_FIXED, *space.names])
        for i, (rec, row, group) in enumerate(zip(recs, y, groups, strict=True)):
            name = f"probe_{i:04d}.npz"
            np.savez(root / name, t=np.arange(rec.n_samples) / rec.rate, data=rec.data,
                     channels=np.array(rec.channels))
            out.writerow([name, rec.action, str(group), *(repr(float(v)) for v in row)])
    return root


def _space(root: Path, properties) -> PropertySpace:
    if properties is not None:
        return as_space(properties)
    spec = root / PROPERTIES_FILE
    if not spec.is_file():
        return as_space(None)
    try:
        raw = json.loads(read_text(spec, RecordingFileError))
    except json.JSONDecodeError as exc:
        raise RecordingFileError(str(spec), None, f"not valid JSON: {exc.msg}",
                                 line=exc.lineno) from None
    try:
        return PropertySpace.from_dict(raw)
    except (ValueError, TypeError) as exc:
        raise RecordingFileError(str(spec), None, str(exc)) from None


def _read_labels(labels: Path, space: PropertySpace) -> list[tuple[int, dict]]:
    src = str(labels)
    with labels.open(newline="") as fh:
        reader = csv.reader(fh)
        header = [h.strip() for h in next(reader, [])]
        for col in (*_FIXED, *space.names):
            if col not in header:
                hint = ("" if col in _FIXED or space.names != PROPERTIES else
                        f"; labels of other properties need {PROPERTIES_FILE} or properties=")
                raise RecordingFileError(src, col, f"line 1 has no column {col!r} (it has: "
                                         f"{', '.join(header) or 'nothing'}){hint}", line=1)
        extra = [h for h in header if h not in (*_FIXED, *space.names)]
        if extra:
            raise RecordingFileError(src, extra[0], f"line 1: column {extra[0]!r} is neither "
                                     f"{', '.join(_FIXED)} nor a property of the space "
                                     f"{list(space.names)}", line=1)
        out = []
        where = {}  # file -> line, object -> (line, labels): duplicates and contradictions
        for line, cells in enumerate(reader, start=2):
            if not any(c.strip() for c in cells):
                continue  # a blank line
            if len(cells) != len(header):
                raise RecordingFileError(src, None, f"has {len(cells)} cells; the header has "
                                         f"{len(header)}", line=line)
            row = dict(zip(header, (c.strip() for c in cells), strict=True))
            for col in _FIXED:
                if not row[col]:
                    raise RecordingFileError(src, col, "is empty", line=line)
            for j, name in enumerate(space.names):
                value = _number(row[name], src, line, name)
                lo, hi = space.low[j], space.high[j]
                if not lo <= value <= hi:
                    raise RecordingFileError(src, name, f"is {value:g}, outside the property's "
                                             f"bounds [{lo:g}, {hi:g}]", line=line)
                row[name] = value
            if row["file"] in where:
                raise RecordingFileError(src, "file", f"lists {row['file']!r} again (line "
                                         f"{where[row['file']]} lists it already): one row "
                                         "per probe", line=line)
            where[row["file"]] = line
            labels_ = tuple(row[n] for n in space.names)
            before = where.setdefault(("object", row["object"]), (line, labels_))
            if before[1] != labels_:
                raise RecordingFileError(
                    src, "object", f"labels object {row['object']!r} "
                    f"{dict(zip(space.names, labels_, strict=True))}, but line {before[0]} "
                    f"labels it {dict(zip(space.names, before[1], strict=True))}: the probes "
                    "of one object share its labels", line=line)
            out.append((line, row))
    if not out:
        raise RecordingFileError(src, None, "lists no probe")
    return out


def _number(cell: str, src: str, line: int, column: str) -> float:
    try:
        value = float(cell)
    except ValueError:
        value = float("nan")
    if not np.isfinite(value):
        raise RecordingFileError(src, column, f"expected a finite number; got {cell!r}",
                                 line=line)
    return value


def _read_probe(file: Path, action: str, labels: Path, line: int) -> HapticRecording:
    if not file.is_file():
        raise RecordingFileError(str(labels), "file", f"names {file.name!r}, which does not "
                                 f"exist in {file.parent}", line=line)
    src = str(file)
    if file.suffix.lower() == ".csv":
        t, data, channels = _read_csv(file)  # checked line by line there
    elif file.suffix.lower() == ".npz":
        t, data, channels = _read_npz(file)
    else:
        raise RecordingFileError(str(labels), "file", f"names {file.name!r}: a probe file "
                                 f"must be .csv or .npz", line=line)
    try:
        return HapticRecording.from_samples(t, data, channels, action,
                                            meta={"source_file": src})
    except RecordingError as exc:
        raise RecordingFileError(src, None, str(exc)) from None


def _read_csv(file: Path):
    src = str(file)
    with file.open(newline="") as fh:
        reader = csv.reader(fh)
        header = [h.strip() for h in next(reader, [])]
        if not header or header[0] != "t":
            raise RecordingFileError(src, "t", "line 1 must start with the timestamp column "
                                     "'t' (seconds), then one column per channel", line=1)
        rows, lines = [], []
        for line, cells in enumerate(reader, start=2):
            if not any(c.strip() for c in cells):
                continue
            if len(cells) != len(header):
                raise RecordingFileError(src, None, f"has {len(cells)} cells; the header has "
                                         f"{len(header)}", line=line)
            rows.append([_number(c, src, line, header[j]) for j, c in enumerate(cells)])
            lines.append(line)
    if len(rows) < 2:
        raise RecordingFileError(src, None, f"holds {len(rows)} sample(s); a probe needs at "
                                 f"least 2")
    for i, name in enumerate(header[1:]):
        try:
            _check_name(name, i)
        except RecordingError as exc:
            raise RecordingFileError(src, name, f"line 1: {exc}", line=1) from None
    arr = np.array(rows)
    back = np.flatnonzero(np.diff(arr[:, 0]) <= 0)
    if len(back):  # name the line, as from_samples cannot
        i = int(back[0]) + 1
        what = "repeats" if arr[i, 0] == arr[i - 1, 0] else "goes back from"
        raise RecordingFileError(src, "t", f"timestamps must be strictly increasing: "
                                 f"t = {arr[i, 0]:g} s {what} the line before's "
                                 f"{arr[i - 1, 0]:g} s", line=lines[i])
    return arr[:, 0], arr[:, 1:], header[1:]


def _read_npz(file: Path):
    src = str(file)
    try:
        with np.load(file, allow_pickle=False) as npz:
            missing = [k for k in ("t", "data", "channels") if k not in npz.files]
            if missing:
                raise RecordingFileError(src, missing[0], f"missing array (it has: "
                                         f"{', '.join(npz.files) or 'none'})")
            t, data, channels = npz["t"], npz["data"], npz["channels"]
    except RecordingFileError:
        raise  # a ValueError too, but already the precise one
    except (OSError, ValueError) as exc:
        raise RecordingFileError(src, None, f"cannot be read as NPZ: {exc}") from None
    if channels.dtype.kind not in "US":
        raise RecordingFileError(src, "channels", f"must hold strings; got {channels.dtype}")
    names = [c.decode("utf-8", "replace") if isinstance(c, bytes) else str(c)
             for c in channels.reshape(-1).tolist()]
    return t, data, names
