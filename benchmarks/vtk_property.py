"""VTK's volume property for the 1D part of a bivar transfer function: the peer's settings, shared by
bench_gl.py (VTK's projected tetrahedra per frame) and bench_oneshot.py (VTK's first frame)."""
from __future__ import annotations


def vtk_volume_property(tf):
    """VTK's volume property for the 1D part of `tf` (linear colour and opacity, no shading)."""
    import vtk

    t1d = tf.transfer1d
    color = vtk.vtkColorTransferFunction()
    opacity = vtk.vtkPiecewiseFunction()
    # VTK's PT: alpha = 1 - exp(-attenuation * thickness / unit_distance) with the
    # attenuation (the scalar opacity) stored in 8 bits, so at most 1: scale our
    # extinction a/u into [0, 1] and the unit distance with it (same product).
    scale = max(1.0, float(t1d.rgba[:, 3].max()))
    for s, (r, g, b, a) in zip(t1d.s, t1d.rgba):
        color.AddRGBPoint(float(s), float(r), float(g), float(b))
        opacity.AddPoint(float(s), float(a) / scale)
    prop = vtk.vtkVolumeProperty()
    prop.SetColor(color)
    prop.SetScalarOpacity(opacity)
    prop.SetScalarOpacityUnitDistance(tf.unit_distance / scale)
    prop.SetInterpolationTypeToLinear()
    prop.ShadeOff()
    return prop
