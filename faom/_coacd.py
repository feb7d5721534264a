"""CoACD in a child process: ``python -m faom._coacd IN.npz OUT.npz JSON_OPTIONS``.

CoACD is native code that can crash (segfault) on some open or non-manifold meshes; running it
in its own process lets :func:`faom.urdf_io.convex_pieces` fall back instead of dying with it.
IN holds ``vertices`` and ``faces``; OUT gets ``v<k>`` / ``f<k>`` per convex piece.
"""

from __future__ import annotations

import json
import sys

import numpy as np


def main(argv: list[str]) -> int:
    import coacd

    src, dst, opts = argv[0], argv[1], json.loads(argv[2])
    z = np.load(src)
    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(z["vertices"], z["faces"]), **opts)
    out = {}
    for k, (v, f) in enumerate(parts):
        out[f"v{k}"] = np.asarray(v, dtype=np.float64)
        out[f"f{k}"] = np.asarray(f, dtype=np.int64)
    np.savez(dst, **out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
