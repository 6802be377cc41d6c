"""C export of the quadsym controller: model -> generate -> build -> prove.

``export_c`` (quadsym_codegen.export) writes the CasADi-generated step plus the C API;
quadsym_codegen.build compiles it with the strict flags and loads it (ctypes);
quadsym_codegen.sil flies it against the CasADi plant; quadsym_codegen.cross sizes it for a
Cortex-M4F; quadsym_codegen.bench times it.  ``quadsym`` never imports this package.
"""
from quadsym.lazy import lazy_exports

#: Public name -> its module; loaded on first use (PEP 562), so that ``quadsym export-c
#: --help`` (:mod:`quadsym_codegen.cli`) imports neither numpy nor CasADi.
_EXPORTS = {"export_c": "export", "load_export": "export", "ExportOptions": "options",
            "ExportError": "options"}
__all__ = sorted(_EXPORTS)

__getattr__ = lazy_exports(__name__, _EXPORTS)
