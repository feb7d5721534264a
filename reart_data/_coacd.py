"""CoACD in a child process: ``python -m reart_data._coacd IN.npz OUT.npz JSON_OPTIONS``.

CoACD is native code that can crash (segfault) on some open or non-manifold meshes; running it
in its own process lets :func:`reart_data.collision.run_coacd` fall back instead of dying with it.
IN holds ``vertices`` and ``faces``; OUT gets ``n`` and ``v<k>`` / ``f<k>`` per convex piece;
JSON_OPTIONS are the keyword arguments of ``coacd.run_coacd``.
"""

from __future__ import annotations

import json
import sys

import numpy as np


def main(argv: list[str]) -> int:
    import coacd

    src, dst, opts = argv[0], argv[1], json.loads(argv[2])
    with np.load(src) as z:
        mesh = coacd.Mesh(z["vertices"], z["faces"])
    coacd.set_log_level("error")
    parts = coacd.run_coacd(mesh, **opts)
    out = {"n": np.array(len(parts))}
    for k, (v, f) in enumerate(parts):
        out[f"v{k}"] = np.asarray(v, dtype=np.float64)
        out[f"f{k}"] = np.asarray(f, dtype=np.int64)
    np.savez(dst, **out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
