"""The exceptions bivar raises for bad input.

Every message names the file, array, widget or field at fault, so that the CLI
and the Blender UI can show it as it is, without a traceback.
"""


class BivarError(Exception):
    """Base of every error that reports bad input rather than a bug."""


class MeshError(BivarError):
    """A mesh file or array that cannot be turned into a tetrahedral mesh."""


class TransferFunctionError(BivarError):
    """A `bivar-tf/1` transfer function that fails validation."""


class CameraError(BivarError):
    """A `bivar-camera/1` camera that fails validation."""


class CostError(BivarError):
    """Work or memory beyond what this machine has; the message gives the estimate and the limit."""


class NumericRangeError(BivarError):
    """Input whose sizes would overflow the floats of the pipeline (inf or NaN pixels, a blank image)."""


class OutputError(BivarError):
    """An output file that cannot be written, or whose writing would destroy an input (`bivar.io.output`)."""
