"""A lab's recordings folder: labels table, probe files, errors that name file, line, column."""

import csv

import numpy as np
import pytest
from foreign_data import SQUEEZE_CHANNELS, write_squeeze_folder

from beliefplan.errors import RecordingFileError
from beliefplan.io import load_recordings
from beliefplan.properties import PROPERTIES, PropertySpace


def _folder(tmp_path, labels, probes=None, header=("file", "action", "object", *PROPERTIES)):
    with (tmp_path / "labels.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(labels)
    for name, text in (probes or {}).items():
        (tmp_path / name).write_text(text)
    return tmp_path


PROBE = "t,gripper.force.z\n0.0,1.0\n0.01,2.0\n0.02,3.0\n"
ROW = ["p.csv", "squeeze", "obj1", *["0.5"] * 6]


def test_a_squeeze_folder_loads_in_its_own_units(tmp_path):
    forces = write_squeeze_folder(tmp_path, n_objects=3, probes=2, seed=0)
    probes = load_recordings(tmp_path)
    assert len(probes) == 6 and probes.properties.names == ("break_force",)
    assert probes.properties.units == ("N",) and probes.y.shape == (6, 1)
    np.testing.assert_allclose(probes.y[:, 0], np.repeat(forces, 2), atol=1e-4)
    assert probes.groups.tolist() == ["obj000", "obj000", "obj001", "obj001", "obj002",
                                      "obj002"]
    rec = probes.recordings[0]
    assert rec.channels == SQUEEZE_CHANNELS and rec.action == "squeeze"
    info = rec.meta["resampled_from"]
    # the file's jittery ~10 ms clock, resampled at the median interval's rate
    assert 6e-3 < info["median_interval_s"] < 14e-3 and rec.rate == info["rate_hz"]
    assert info["largest_gap_s"] <= 0.014 + 1e-6
    assert rec.meta["source_file"].endswith("obj000_0.csv")


def test_npz_probes_and_the_default_space(tmp_path):
    t = np.linspace(0, 1, 50)
    np.savez(tmp_path / "p.npz", t=t, data=np.column_stack([t, t**2]),
             channels=np.array(["imu.A1.x", "imu.A1.y"]))
    probes = load_recordings(_folder(tmp_path, [["p.npz", "tap", "o", *["0.25"] * 6]]))
    assert probes.properties.is_default and probes.y.tolist() == [[0.25] * 6]
    np.testing.assert_allclose(probes.recordings[0].channel("imu.A1.y"), t**2, atol=1e-12)


def test_a_space_given_in_python_overrides_the_folder(tmp_path):
    folder = _folder(tmp_path, [["p.csv", "squeeze", "o", "12.5"]], {"p.csv": PROBE},
                     header=("file", "action", "object", "grip_force"))
    space = PropertySpace(["grip_force"], 0.0, 20.0, "N")
    assert load_recordings(folder, properties=space).y.tolist() == [[12.5]]


@pytest.mark.parametrize("labels, probes, header, match", [
    ([ROW], {"p.csv": PROBE}, ("file", "action", *PROPERTIES),
     r"labels.csv, line 1, field 'object': line 1 has no column 'object'"),
    ([["p.csv", "squeeze", "o", "12"]], {"p.csv": PROBE}, ("file", "action", "object", "force"),
     r"field 'hardness'.*need properties.json or properties="),
    ([["p.csv", "squeeze", "o", *["0.5"] * 5, "x"]], {"p.csv": PROBE}, None,
     r"labels.csv, line 2, field 'adhesiveness': expected a finite number; got 'x'"),
    ([["p.csv", "squeeze", "o", "1.5", *["0.5"] * 5]], {"p.csv": PROBE}, None,
     r"line 2, field 'hardness': is 1.5, outside the property's bounds \[0, 1\]"),
    ([ROW, ["q.csv", "squeeze", "o", *["0.5"] * 6]], {"p.csv": PROBE}, None,
     r"labels.csv, line 3, field 'file': names 'q.csv', which does not exist"),
    ([ROW], {"p.csv": "t,gripper.force.z\n0.0,1\n0.01,x\n"}, None,
     r"p.csv, line 3, field 'gripper.force.z': expected a finite number; got 'x'"),
    ([ROW], {"p.csv": "time,gripper.force.z\n0,1\n1,2\n"}, None,
     r"p.csv, line 1, field 't': line 1 must start with the timestamp column"),
    ([ROW], {"p.csv": "t,gripper.force.z\n0.0,1\n0.02,2\n0.01,3\n"}, None,
     r"p.csv, line 4, field 't': timestamps must be strictly increasing: t = 0.01 s goes "
     r"back from the line before's 0.02 s"),
    ([ROW], {"p.csv": "t,gripper.force.z\n0.0,1\n0.01,2\n0.01,3\n"}, None,
     r"p.csv, line 4, field 't': .* t = 0.01 s repeats"),
    ([ROW], {"p.csv": "t,gripper.force\n0.0,1\n0.01,2\n"}, None,
     r"p.csv, line 1, field 'gripper.force': line 1: channel 0 is named 'gripper.force'; "
     r"expected '<source>.<sensor>.<component>'"),
    ([ROW + ["extra"]], {"p.csv": PROBE}, None, r"line 2: has 10 cells; the header has 9"),
    ([ROW, ROW], {"p.csv": PROBE}, None,
     r"labels.csv, line 3, field 'file': lists 'p.csv' again \(line 2 lists it already\)"),
    ([ROW, ["q.csv", "squeeze", "obj1", "0.25", *["0.5"] * 5]],
     {"p.csv": PROBE, "q.csv": PROBE}, None,
     r"labels.csv, line 3, field 'object': labels object 'obj1' \{'hardness': 0.25, .*\}, "
     r"but line 2 labels it \{'hardness': 0.5, .*\}"),
    ([ROW, ["q.csv", "squeeze", "obj2", *["0.5"] * 6]],
     {"p.csv": PROBE, "q.csv": "t,gripper.force.z,gripper.pos.x\n0.0,1,0\n0.01,2,0\n"}, None,
     r"q.csv: its channels \['gripper.force.z', 'gripper.pos.x'\] differ in gripper.pos.x "
     r"from those of 'p.csv', the first 'squeeze' probe"),
])
def test_bad_folders_name_the_file_line_and_column(tmp_path, labels, probes, header, match):
    kw = {} if header is None else {"header": header}
    folder = _folder(tmp_path, labels, probes, **kw)
    with pytest.raises(RecordingFileError, match=match):
        load_recordings(folder)


def test_a_missing_folder_or_labels_table(tmp_path):
    with pytest.raises(RecordingFileError, match="no such folder"):
        load_recordings(tmp_path / "nowhere")
    with pytest.raises(RecordingFileError, match=r"labels\.csv: missing"):
        load_recordings(tmp_path)


def test_npz_channel_names_stored_as_bytes(tmp_path):
    np.savez(tmp_path / "p.npz", t=np.arange(3.0), data=np.zeros((3, 1)),
             channels=np.array([b"imu.A1.x"]))
    probes = load_recordings(_folder(tmp_path, [["p.npz", "tap", "o", *["0.5"] * 6]]))
    assert probes.recordings[0].channels == ("imu.A1.x",)


def test_an_npz_without_its_arrays(tmp_path):
    np.savez(tmp_path / "p.npz", t=np.arange(3.0), data=np.zeros((3, 1)))
    folder = _folder(tmp_path, [["p.npz", "tap", "o", *["0.5"] * 6]])
    with pytest.raises(RecordingFileError, match=r"p.npz, field 'channels': missing array") as e:
        load_recordings(folder)
    assert e.value.field == "channels" and "cannot be read" not in str(e.value)  # not rewrapped
