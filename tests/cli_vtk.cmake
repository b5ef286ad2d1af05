# [output] vtk = true (label cli): the ParaView series of `liebeam simulate`,
# parsed back with Python's XML parser and with VTK's own reader (Debian
# python3-vtk9, which ./dev installs; the test fails, not skips, without it):
# well-formed files, arrays of the right sizes, positions equal to
# trajectory.csv's, frames equal to its rotation vectors' exp, the initial
# velocities and the stress-free reference; tools/plot.py renders it.

if(TARGET liebeam_cli AND COMMAND liebeam_cli_test)
  liebeam_cli_test(vtk_output "P='${PROJECT_SOURCE_DIR}/tools/plot.py'\n" [=[
flying_beam
run 0 "$L" simulate "$FB" --quiet --set output.vtk=true --set output.every=50 --set integrator.duration=0.2 --out "$D/run"
[ -s "$D/run/trajectory.pvd" ] || fail "no trajectory.pvd"
[ "$(ls "$D/run/vtk" | wc -l)" -eq 5 ] || fail "vtk/: $(ls "$D/run/vtk")"
/usr/bin/python3 - "$D/run" <<'PY' || fail "vtk files"
import csv, os, sys
import xml.etree.ElementTree as ET
import numpy as np
import vtk

run = sys.argv[1]
frames = [(float(d.get("timestep")), d.get("file")) for d in ET.parse(f"{run}/trajectory.pvd").getroot().iter("DataSet")]
rows = list(csv.DictReader(open(f"{run}/trajectory.csv")))
times = sorted({float(r["t"]) for r in rows})
assert [t for t, _ in frames] == times, (frames, times)

def exp_so3(w):
    th = np.linalg.norm(w)
    K = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    if th < 1e-12:
        return np.eye(3) + K
    return np.eye(3) + np.sin(th) / th * K + (1 - np.cos(th)) / th**2 * K @ K

for k, (t, f) in enumerate(frames):
    root = ET.parse(os.path.join(run, f)).getroot()
    piece = root.find("PolyData/Piece")
    assert piece.get("NumberOfPoints") == "17" and piece.get("NumberOfLines") == "16"
    a = {d.get("Name"): np.array(d.text.split(), dtype=float).reshape(-1, int(d.get("NumberOfComponents", "1")))
         for d in root.iter("DataArray")}
    for name, shape in {"points": (17, 3), "d1": (17, 3), "d2": (17, 3), "d3": (17, 3), "velocity": (17, 3),
                        "angular_velocity": (17, 3), "strain": (16, 6), "stress": (16, 6),
                        "connectivity": (32, 1), "offsets": (16, 1)}.items():
        assert a[name].shape == shape, (name, a[name].shape)
    assert float(a["TimeValue"][0, 0]) == t
    sel = sorted((r for r in rows if float(r["t"]) == t), key=lambda r: int(r["node"]))
    xyz = np.array([[float(r[c]) for c in "xyz"] for r in sel])
    assert np.abs(a["points"] - xyz).max() == 0, np.abs(a["points"] - xyz).max()
    for n, r in enumerate(sel):
        R = exp_so3(np.array([float(r[c]) for c in ("rx", "ry", "rz")]))
        D = np.column_stack([a["d1"][n], a["d2"][n], a["d3"][n]])
        assert np.abs(D - R).max() < 1e-12, np.abs(D - R).max()
    if k == 0:  # [initial] velocity (0, 0, 1), angular velocity (0, 0, 0.5); a stress-free reference
        assert np.abs(a["velocity"] - [0, 0, 1]).max() < 1e-12
        assert np.abs(a["angular_velocity"] - [0, 0, 0.5]).max() < 1e-12
        assert np.abs(a["stress"]).max() < 1e-9
    reader = vtk.vtkXMLPolyDataReader()
    reader.SetFileName(os.path.join(run, f))
    reader.Update()
    pd = reader.GetOutput()
    assert pd.GetNumberOfPoints() == 17 and pd.GetNumberOfLines() == 16
    assert pd.GetCellData().GetArray("stress").GetNumberOfComponents() == 6
    assert abs(pd.GetPoints().GetPoint(16)[0] - a["points"][16, 0]) == 0
print("vtk: frames", len(frames), "ok")
PY
run 0 /usr/bin/python3 "$P" vtk "$D/run"
[ "$(head -c 8 "$D/run/vtk.png" | od -An -tx1 | tr -d ' \n')" = 89504e470d0a1a0a ] || fail "vtk.png is not a PNG"
mkdir -p "$D/empty"
run 2 /usr/bin/python3 "$P" vtk "$D/empty"
grep -q 'trajectory.pvd not found' "$D/stderr" || fail "no clear error: $(cat "$D/stderr")"
]=])
endif()
