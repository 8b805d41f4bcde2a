"""``cgdsl view FILE.cg``: a browser preview that rebuilds when the script is saved.

A small stdlib HTTP server on 127.0.0.1 (:mod:`cgdsl.viewer.server`) serves a static page
bundled in the package (three.js copied from npm into ``static/three``: no network at run
time), the model as GLB (:mod:`cgdsl.render.glb`, with the overlays as line nodes) and the
script's state (echo output, warnings, errors with FILE:LINE:COL, parameters) as JSON.

An adapter beside cgdsl.eval: evaluates through :mod:`cgdsl.render.evaluate`; must not
import cgdsl.kernel.
"""
