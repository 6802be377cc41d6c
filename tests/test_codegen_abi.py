"""A header of one export compiled against the library of another fails at link time.

Before, the double and float exports had the same symbol names and different struct
layouts: a float header linked with a double library compiled and linked silently, and
the step then read the struct wrongly (rc 4, "bad quaternion", for q = (1, 0, 0, 0)).  The
public symbols now carry the precision and a hash of the layout (``abi_tag``); the header
maps the plain names to them.  Oracle: the linker itself, through the real compiler.
"""
import subprocess

import pytest

from quadsym_codegen.build import compiler
from quadsym_codegen.export import abi_tag, export_c

MAIN = r"""
#include <stdio.h>
#include "quadsym_ctrl.h"
int main(void) {
  quadsym_ctrl_t c;
  quadsym_real x[13] = {0}, r[3] = {0}, w[4];
  int rc;
  x[6] = (quadsym_real)1;                 /* q = (1, 0, 0, 0): a valid state */
  quadsym_ctrl_init(&c);
  rc = quadsym_ctrl_step(&c, x, r, w);
  printf("rc=%d tag=%s\n", rc, QUADSYM_CTRL_ABI_TAG);
  return rc;
}
"""


@pytest.fixture(scope="module")
def exports(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("abi")
    return {p: export_c(tmp / p, precision=p, vectors=False) for p in ("double", "float")}


def _build(tmp_path, header_of, library_of):
    main = tmp_path / "main.c"
    main.write_text(MAIN)
    exe = tmp_path / "prog"
    objs = []
    for src in library_of.sources:            # the library, compiled with its own header
        obj = tmp_path / f"{src.stem}.o"
        subprocess.run([compiler(), "-std=c99", "-O1", "-I", str(library_of.out_dir), "-c", str(src),
                        "-o", str(obj)], check=True, capture_output=True)
        objs.append(str(obj))
    return subprocess.run([compiler(), "-std=c99", "-I", str(header_of.out_dir), str(main), *objs,
                           "-o", str(exe), "-lm"], capture_output=True, text=True), exe


@pytest.mark.parametrize("header,library", [("float", "double"), ("double", "float")])
def test_a_precision_mismatch_is_a_link_error(tmp_path, exports, header, library):
    res, _ = _build(tmp_path, exports[header], exports[library])
    assert res.returncode != 0
    tag = exports[header].manifest["abi_tag"]
    assert f"undefined reference to `quadsym_ctrl_init_{tag}'" in res.stderr or \
        f"quadsym_ctrl_init_{tag}" in res.stderr, res.stderr


@pytest.mark.parametrize("precision", ["double", "float"])
def test_the_matching_header_links_and_steps(tmp_path, exports, precision):
    res, exe = _build(tmp_path, exports[precision], exports[precision])
    assert res.returncode == 0, res.stderr
    run = subprocess.run([str(exe)], capture_output=True, text=True)
    assert run.returncode == 0 and run.stdout.strip() == f"rc=0 tag={exports[precision].manifest['abi_tag']}"


def test_the_tag_names_the_precision_and_changes_with_the_layout():
    assert abi_tag("double", 35).startswith("f64_") and abi_tag("float", 35).startswith("f32_")
    assert abi_tag("double", 35) != abi_tag("double", 36)
    assert abi_tag("double", 35)[4:] == abi_tag("float", 35)[4:]


def test_the_docs_give_the_struct_sizes_of_the_export():
    """The sizes docs/c_export.md and docs/simulation.md quote are the committed export's."""
    import json
    import re
    from pathlib import Path
    from quadsym import layout
    from quadsym.theta import CONTROLLER_THETA_NAMES
    root = Path(__file__).resolve().parents[1]
    man = json.loads((root / "generated" / "manifest.json").read_text())
    c_doc = (root / "docs" / "c_export.md").read_text()
    m = re.search(r"params \((\d+) named fields\) \+ mem\[(\d+)\] \+ aux\[(\d+)\].*?derived\[(\d+)\]",
                  c_doc, re.S)
    assert m and tuple(map(int, m.groups())) == (len(CONTROLLER_THETA_NAMES), layout.NMEM,
                                                 layout.NAUX, man["params_function"]["n_derived"])
    assert f"packs the {len(CONTROLLER_THETA_NAMES)} named parameters" in c_doc
    assert f"`{'quadsym_ctrl_step_' + man['abi_tag']}`" in c_doc
    assert f"| controller memory ({layout.NMEM}) |" in (root / "docs" / "simulation.md").read_text()
