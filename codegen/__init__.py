"""C export of the quadsym controller (issue 3): model -> generate -> build -> prove.

``export_c`` (codegen.export) writes the CasADi-generated step plus the C API;
codegen.build compiles it with the strict flags and loads it (ctypes);
codegen.sil flies it against the CasADi plant; codegen.cross sizes it for a
Cortex-M4F; codegen.bench times it.  ``quadsym`` never imports this package.
"""
from .export import export_c, load_export  # noqa: F401
