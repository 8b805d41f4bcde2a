"""Makes the shared kernel test helpers (subd_meshes, nu_reference, isect_shapes) importable
from the per-package test folders below this one."""

import sys
from pathlib import Path

_HERE = str(Path(__file__).resolve().parent)
if _HERE not in sys.path:
    sys.path.insert(0, _HERE)
