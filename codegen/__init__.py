"""C export of the quadsym controller: model -> generate -> build -> prove.

``export_c`` (quadsym_codegen.export) writes the CasADi-generated step plus the C API;
quadsym_codegen.build compiles it with the strict flags and loads it (ctypes);
quadsym_codegen.sil flies it against the CasADi plant; quadsym_codegen.cross sizes it for a
Cortex-M4F; quadsym_codegen.bench times it.  ``quadsym`` never imports this package.
"""
from .export import export_c, load_export  # noqa: F401
