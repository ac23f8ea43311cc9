"""Renders the last frame of a fracdem run with ParaView: sphere glyphs scaled by radius and
coloured by material, yielded (plastic) grains in red.

Usage: pvbatch apps/fracdem_paraview.py runs/<case>/result.xmf OUT.png [--whole]

`fracdem plot RUN --paraview` runs it (under xvfb-run when there is no display). The particles
are cut by the plane y = mid-cell (the half y > mid is left out, --whole keeps it), so that the
inside of the cell shows: in a fracture cell, the proppant pack between the two shale blocks
and the plastic zone under the proppant. The material names come from the case text in
result.h5 (/case) when h5py can read it; otherwise the legend says "material N".
"""

import os
import re
import sys

from paraview import servermanager
from paraview.simple import (Calculator, Clip, ColorBy, GetActiveViewOrCreate,
                             GetAnimationScene, GetColorTransferFunction, GetScalarBar, Glyph,
                             OpenDataFile, Render, SaveScreenshot, Show, Text)
from vtk.util.numpy_support import vtk_to_numpy

# Colour-blind-safe (Okabe & Ito) in the order of the case's [[material]] tables; the last is
# the yielded grains' red, as in cell_section.png.
# The first two as in cell_section.png (shale grey, proppant sand yellow), then Okabe & Ito.
COLOURS = [(0.60, 0.60, 0.60), (0.95, 0.76, 0.31), (0.0, 0.45, 0.70), (0.0, 0.62, 0.45),
           (0.80, 0.47, 0.65), (0.34, 0.71, 0.91)]
PLASTIC = (0.70, 0.09, 0.17)  # yielded shale, dark red as in cell_section.png


def material_names(xmf):
    """Names of the case's [[material]] tables in order (their index is a particle's material)."""
    try:
        import h5py
        with h5py.File(os.path.join(os.path.dirname(xmf) or ".", "result.h5"), "r") as f:
            text = f["case"][()]
        text = text.decode() if isinstance(text, bytes) else str(text)
    except Exception:  # no h5py in ParaView's Python: the legend falls back to indices
        return []
    names, in_material = [], False
    for line in text.splitlines():
        s = line.split("#", 1)[0].strip()
        if s.startswith("["):
            in_material = s == "[[material]]"
            continue
        m = re.match(r'name\s*=\s*"([^"]*)"', s)
        if in_material and m:
            names.append(m.group(1))
            in_material = False
    return names


def main(argv):
    args = [a for a in argv if not a.startswith("--")]
    if len(args) != 2:
        sys.stderr.write(__doc__)
        return 1
    xmf, png = args
    whole = "--whole" in argv
    reader = OpenDataFile(xmf)
    if reader is None:
        sys.stderr.write(f"ParaView cannot open {xmf}\n")
        return 1
    times = list(getattr(reader, "TimestepValues", []) or [])
    t_last = times[-1] if times else 0.0
    # Every filter and the view run at the animation time, which starts at the first frame.
    scene = GetAnimationScene()
    scene.UpdateAnimationUsingDataTimeSteps()
    scene.AnimationTime = t_last
    reader.UpdatePipeline(t_last)
    names = material_names(xmf)
    info = reader.GetDataInformation()
    bounds = info.GetBounds()
    point_arrays = reader.PointData.keys()
    n_mat = max(len(names), int(reader.PointData["material"].GetRange()[1]) + 1) \
        if "material" in point_arrays else 1
    # One category per material, and one more (n_mat) for yielded grains of any material.
    calc = Calculator(Input=reader)
    calc.ResultArrayName = "category"
    mat = "material" if "material" in point_arrays else "0"
    calc.Function = f"{mat}*(1-plastic)+{n_mat}*plastic" if "plastic" in point_arrays else mat
    src = calc
    if not whole:
        clip = Clip(Input=calc)
        clip.ClipType = "Plane"
        clip.ClipType.Origin = [0.5 * (bounds[0] + bounds[1]), 0.5 * (bounds[2] + bounds[3]),
                                0.5 * (bounds[4] + bounds[5])]
        clip.ClipType.Normal = [0.0, 1.0, 0.0]
        clip.Crinkleclip = 1  # keeps whole points, not a sliced geometry
        clip.Invert = 0  # keeps y > mid: the camera below looks at the cut face
        src = clip
    glyph = Glyph(Input=src, GlyphType="Sphere")
    glyph.ScaleArray = ["POINTS", "radius"]
    glyph.ScaleFactor = 2.0  # the sphere source has radius 0.5
    glyph.GlyphMode = "All Points"
    glyph.GlyphType.ThetaResolution = 16
    glyph.GlyphType.PhiResolution = 12
    view = GetActiveViewOrCreate("RenderView")
    view.ViewTime = t_last
    view.ViewSize = [1400, 1000]
    view.Background = [1.0, 1.0, 1.0]
    try:
        view.UseColorPaletteForBackground = 0
    except AttributeError:
        pass
    view.OrientationAxesVisibility = 1
    disp = Show(glyph, view)
    ColorBy(disp, ("POINTS", "category"))
    lut = GetColorTransferFunction("category")
    lut.InterpretValuesAsCategories = 1
    # The legend lists the categories the frame holds (a case may define unused materials).
    calc.UpdatePipeline(t_last)
    data = servermanager.Fetch(calc)
    present = set(int(v) for v in vtk_to_numpy(data.GetPointData().GetArray("category"))) \
        if data.GetPointData().GetArray("category") is not None else set(range(n_mat + 1))
    annotations, colours = [], []
    for k in range(n_mat):
        annotations += [str(k), names[k] if k < len(names) else f"material {k}"]
        colours += list(COLOURS[k % len(COLOURS)])
    annotations += [str(n_mat), "yielded (plastic)"]
    colours += list(PLASTIC)
    lut.Annotations = [a for k in range(0, len(annotations), 2) if int(annotations[k]) in present
                       for a in annotations[k:k + 2]]
    lut.IndexedColors = [c for k in range(n_mat + 1) if k in present
                         for c in colours[3 * k:3 * k + 3]]
    disp.SetScalarBarVisibility(view, True)
    bar = GetScalarBar(lut, view)
    bar.Title = "grains"
    bar.ComponentTitle = ""
    bar.LabelColor = [0.0, 0.0, 0.0]
    bar.TitleColor = [0.0, 0.0, 0.0]
    bar.TitleFontSize = 20
    bar.LabelFontSize = 18
    bar.ScalarBarLength = 0.3
    bar.WindowLocation = "Upper Right Corner"
    src.UpdatePipeline(t_last)
    shown = src.GetDataInformation().GetNumberOfPoints()
    title = Text(Text=f"{os.path.basename(os.path.dirname(os.path.abspath(xmf)))}: last frame, "
                      f"t = {t_last:.4g} s, {shown} of {info.GetNumberOfPoints()} particles"
                      + ("" if whole else " (the half y > mid-cell)"))
    tdisp = Show(title, view)
    tdisp.Color = [0.0, 0.0, 0.0]
    tdisp.FontSize = 20
    tdisp.WindowLocation = "Upper Left Corner"
    # Looking along +y at the cut face, a little from above, z up.
    cx, cy, cz = (0.5 * (bounds[0] + bounds[1]), 0.5 * (bounds[2] + bounds[3]),
                  0.5 * (bounds[4] + bounds[5]))
    size = max(bounds[1] - bounds[0], bounds[3] - bounds[2], bounds[5] - bounds[4])
    view.CameraFocalPoint = [cx, cy, cz]
    view.CameraPosition = [cx + 1.5 * size, cy - 2.6 * size, cz + 1.2 * size]
    view.CameraViewUp = [0.0, 0.0, 1.0]
    view.ResetCamera()
    Render(view)
    SaveScreenshot(png, view, ImageResolution=[1400, 1000])
    cat = vtk_to_numpy(data.GetPointData().GetArray("category")) \
        if data.GetPointData().GetArray("category") is not None else []
    print(f"wrote {png} (frame at t = {t_last:g} s, {info.GetNumberOfPoints()} particles, "
          f"{int(sum(1 for c in cat if c == n_mat))} yielded)", flush=True)
    # Debian's ParaView on Xvfb (Mesa) can fail a GLX call while tearing the window down at
    # exit (GLXBadContext), which would turn a written PNG into a failure; nothing is left to
    # do, so the process ends here.
    sys.stderr.flush()
    os._exit(0)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
