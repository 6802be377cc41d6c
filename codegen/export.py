"""Export one controller step as embedded C: model -> generate -> (build is build.py).

:func:`export_c` writes, into ``out_dir``:

``<prefix>_ctrl_casadi.c/.h``
    CasADi's C of the two halves of :func:`quadsym.controller.controller_split` -- the
    very graph that :func:`quadsym.controller.controller_function`, the Python
    reference (:class:`quadsym.Controller`) and the simulator evaluate:
    ``<prefix>_ctrl_casadi_params`` (parameters -> their parameter-only terms, run when
    the parameters change) and ``<prefix>_ctrl_casadi`` (one sample), after the
    lexical rewrites of :mod:`quadsym_codegen.postprocess` (and, for float, the
    single-precision rewrite).
``<prefix>_ctrl.h/.c``
    The C API: ``<prefix>_ctrl_t`` (parameters + memory), ``_init`` / ``_reset`` /
    ``_step`` with the input checks and the safe output (templates in
    ``codegen/templates``).
``test_vectors.txt``
    Fixed input/output vectors from the Python reference for the C test program
    (``codegen/ctest``); see :mod:`quadsym_codegen.vectors`.
``manifest.json``
    Provenance: the hash of everything that determined the export (serialized CasADi
    function, parameters, options, CasADi and quadsym versions) and the sha256 of
    each file.  ``tests/test_codegen_export.py`` regenerates ``generated/`` and fails
    on drift.
"""
import hashlib
import json
import tempfile
from dataclasses import dataclass, field, replace
from pathlib import Path
from string import Template

import casadi as ca
import numpy as np

import quadsym
from quadsym import layout
from quadsym.structure import LoopStructure
from quadsym.controller import (QUATERNION_NORM_TOLERANCE, controller_function,
                                controller_split)
from quadsym.params import DEFAULT_CONTROLLER, ControllerConfig, Params, Vehicle
from quadsym.theta import CONTROLLER_THETA_NAMES, controller_theta


from . import plausible_c, postprocess
from .options import MOTOR_ORDER_FRAME, MOTOR_ORDERS, ExportError, ExportOptions

TEMPLATES = Path(__file__).with_name("templates")
FORMAT_VERSION = 1

#: Unit and meaning of every run-time parameter, for the struct's field comments.
PARAM_DOC = {
    "m": ("kg", "mass m"),
    "g": ("m/s^2", "gravity g (NED, +z down)"),
    "Jxx": ("kg m^2", "inertia J (symmetric), xx"),
    "Jxy": ("kg m^2", "inertia J, xy"),
    "Jxz": ("kg m^2", "inertia J, xz"),
    "Jyy": ("kg m^2", "inertia J, yy"),
    "Jyz": ("kg m^2", "inertia J, yz"),
    "Jzz": ("kg m^2", "inertia J, zz"),
    "b": ("N/(rad/s)^2", "rotor lift coefficient b of (10)"),
    "kappa": ("N m/(rad/s)^2", "rotor drag-torque coefficient of (10)"),
    "d": ("m", "rotor arm d of (10)"),
    "omega_min": ("rad/s", "lowest rotor speed (clip; also the safe output)"),
    "omega_max": ("rad/s", "highest rotor speed (clip; not in the paper)"),
    "K_px": ("m/s^2", "K_px of (16)"),
    "K_py": ("m/s^2", "K_py of (16)"),
    "K_pz": ("m/s^2", "K_pz of (16); K_pz + K_dz < g (Remark 2)"),
    "K_dx": ("m/s^2", "K_dx of (16)"),
    "K_dy": ("m/s^2", "K_dy of (16)"),
    "K_dz": ("m/s^2", "K_dz of (16)"),
    "beta_1": ("-", "beta_1 of (32)"),
    "beta_2": ("-", "beta_2 of (32)"),
    "psi_d": ("rad", "desired yaw psi_d, |psi_d| < pi/2 (Assumption 1)"),
    "h": ("s", "sample period 1/rate (Omega_d differences / command filter)"),
    "filter_wn": ("rad/s", "attitude command filter natural frequency (filter mode)"),
    "filter_zeta": ("-", "attitude command filter damping (filter mode)"),
    "arm_cos": ("-", "cos of rotor 1's arm angle: 1 on the + frame, sqrt(1/2) on the X frame"),
    "arm_sin": ("-", "sin of rotor 1's arm angle: 0 on the + frame, sqrt(1/2) on the X frame"),
}

@dataclass
class Export:
    """What :func:`export_c` wrote.

    Parameters
    ----------
    out_dir : pathlib.Path
        The export directory.
    options : ExportOptions
        The options it was generated with.
    manifest : dict
        The provenance manifest (contents of ``manifest.json``).
    theta : numpy.ndarray, shape (25,)
        Default run-time parameters of the struct, in CONTROLLER_THETA_NAMES order, each
        in its SI unit (:data:`PARAM_DOC`).
    function : casadi.Function
        The reference controller step ``(x, ref, mem, theta) -> (w, mem_next, aux)`` the
        C was generated from (:func:`quadsym.controller.controller_function`).
    """

    out_dir: Path
    options: ExportOptions
    manifest: dict
    theta: np.ndarray
    function: ca.Function = field(repr=False)

    @property
    def prefix(self):
        return self.options.prefix

    @property
    def motor_map(self):
        """Output j of ``rotor_speed`` is quadsym's rotor ``motor_map[j]`` (0-based)."""
        return MOTOR_ORDERS[self.options.motor_order]

    def path(self, suffix):
        """``path("_ctrl.c")`` -> out_dir / "<prefix>_ctrl.c".

        Parameters
        ----------
        suffix : str
            File name after the prefix, e.g. ``"_ctrl.h"`` or ``"_ctrl_casadi.c"``.

        Returns
        -------
        pathlib.Path
            ``out_dir / (prefix + suffix)``.
        """
        return self.out_dir / f"{self.prefix}{suffix}"

    @property
    def sources(self):
        return [self.path("_ctrl.c"), self.path("_ctrl_casadi.c")]

    def symbol(self, function):
        """The linker symbol of a public function: ``symbol("step")`` ->
        ``"<prefix>_ctrl_step_<abi tag>"`` (the header maps the plain name to it, see
        :func:`abi_tag`; an export without a tag, from before, has the plain name).

        Parameters
        ----------
        function : str
            ``"init"``, ``"reset"`` or ``"step"``.

        Returns
        -------
        str
            The symbol's name.
        """
        tag = self.manifest.get("abi_tag")
        return f"{self.prefix}_ctrl_{function}" + (f"_{tag}" if tag else "")


def abi_tag(precision, n_derived):
    """The tag the public symbols carry: the arithmetic type and a hash of the struct's
    layout (parameters, memory, diagnostics, derived terms, counters), so a program built
    with one export's header links only against the same export's library.

    Parameters
    ----------
    precision : str
        ``"double"`` or ``"float"``.
    n_derived : int
        Number of parameter-only terms in the struct.

    Returns
    -------
    str
        ``"f64_xxxxxxxx"`` or ``"f32_xxxxxxxx"`` (8 hex digits).
    """
    layout_desc = {"params": list(CONTROLLER_THETA_NAMES), "nmem": layout.NMEM,
                   "naux": layout.NAUX, "nderived": int(n_derived),
                   "counters": ["n_steps", "n_rejected", "n_mem_resets", "last_status"],
                   "internal": ["params_accepted", "derived", "derived_valid", "omega_stop"]}
    h = _sha256(json.dumps(layout_desc, sort_keys=True))[:8]
    return f"{'f32' if precision == 'float' else 'f64'}_{h}"


def _sha256(data):
    return hashlib.sha256(data if isinstance(data, bytes) else data.encode()).hexdigest()


def codegen_options(precision):
    """CasADi CodeGenerator options of the export (documented options of CasADi 3.8).

    Parameters
    ----------
    precision : "double" or "float"
        Sets ``casadi_real``.

    Returns
    -------
    dict
        Options for :class:`casadi.CodeGenerator` (also recorded in the manifest).
    """
    return {"casadi_real": "float" if precision == "float" else "double",
            "casadi_int": "int", "with_header": True, "with_export": False,
            "verbose": False}


def _literal(value, precision):
    """A C literal of ``value`` that round-trips (``repr``), with ``f`` for float."""
    text = repr(float(value))
    if "e" not in text and "." not in text and "inf" not in text and "nan" not in text:
        text += ".0"
    return text + ("f" if precision == "float" else "")


def _generate_casadi(functions, precision, name):
    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator(f"{name}.c", codegen_options(precision))
        for f in functions:
            cg.add(f)
        cg.generate(str(Path(tmp)) + "/")
        raw_c = Path(tmp, f"{name}.c").read_text()
        raw_h = Path(tmp, f"{name}.h").read_text()
    c_src = postprocess.mark_parameters_used(raw_c)
    c_src, n_rewrites = postprocess.assume_nonnull_io(c_src)
    if n_rewrites == 0:   # a CasADi that writes its element access differently
        raise ExportError("assume_nonnull_io found no CasADi element accesses to rewrite")
    c_src, _ = postprocess.explicit_truth_tests(c_src)   # none in some modes (exact, zero)
    if precision == "float":
        c_src = postprocess.to_single_precision(c_src)
        raw_h_f = postprocess.to_single_precision(raw_h)
    else:
        raw_h_f = raw_h
    return raw_c, c_src, raw_h_f


def _reject_unexported_readings(params):
    """The C export carries the default actuator and start-up readings only: ideal rotors
    (``Vehicle.rotor_limits``) and the ``"zero_prev"`` backward start-up
    (``ControllerConfig.backward_start``) are rejected rather than exported silently
    as the defaults."""
    if not isinstance(params, Params):
        return      # None: the defaults; anything else is rejected by _params_of
    default_rotors = Vehicle.rotor_limits
    if params.vehicle.rotor_limits != default_rotors:
        raise ExportError(f"params.vehicle.rotor_limits = {params.vehicle.rotor_limits!r} is not "
                          f"exported: the C controller clips the rotor speeds (rotor_limits = "
                          f"{default_rotors!r}); ideal actuators are a simulation reading only")
    default_start = ControllerConfig.backward_start
    if params.config.backward_start != default_start:
        raise ExportError(f"params.config.backward_start = {params.config.backward_start!r} is not "
                          f"exported: the C controller's backward differences start with "
                          f"backward_start = {default_start!r}")


def _params_of(params, controller, omega_d, attitude_law):
    params = Params() if params is None else params
    if not isinstance(params, Params):
        raise ExportError(f"params = {params!r} must be a quadsym.Params")
    gains = params.gains_for(controller)
    config = replace(params.config, omega_d=omega_d, attitude_law=attitude_law)
    return gains, config, controller_theta(params.vehicle, gains, config)


def export_c(out_dir, controller=DEFAULT_CONTROLLER, precision="double", omega_d=None,
             prefix="quadsym", params=None, vectors=True, attitude_law=None, motor_order="quadsym"):
    """Generate the C export of one controller step into ``out_dir`` (created).

    Parameters
    ----------
    out_dir : path
        Directory to write (existing files of the same names are overwritten).
    controller : "ft" or "pd"
        Finite-time controller (16), (32) or the PD baseline of Remark 3.
    precision : "double" or "float"
        ``<prefix>_real``; a float build uses float arithmetic throughout.
    omega_d : str, optional
        Omega_d mode (quadsym.omega_d, one of quadsym.params.OMEGA_D_MODES); default
        ``params.config.omega_d``.
    prefix : str
        C identifier prefixed to every exported symbol and file name.
    params : quadsym.Params, optional
        Values of the struct's defaults (paper's section 4 if omitted).
    vectors : bool
        Also write ``test_vectors.txt`` from the Python reference.
    attitude_law : str, optional
        "paper" ((29) + (32) as printed) or "hybrid" (invariant to the sign of the measured
        quaternion, quadsym.attitude_law); default ``params.config.attitude_law``.
    motor_order : str
        Order of the ``rotor_speed`` outputs (:data:`MOTOR_ORDERS`): "quadsym" (rotors 1-4
        of ``Vehicle.rotor_table()``), "px4" (PX4 quad-X) or "crazyflie" (M1-M4); the
        last two need ``params.vehicle.frame == "x"``.

    Returns
    -------
    Export
    """
    config0 = params.config if isinstance(params, Params) else ControllerConfig()
    if omega_d is None:     # from the params given (their validity is checked below)
        omega_d = config0.omega_d
    if attitude_law is None:
        attitude_law = config0.attitude_law
    opts = ExportOptions(controller, precision, omega_d, prefix, attitude_law, motor_order)
    _reject_unexported_readings(params)
    vehicle = params.vehicle if isinstance(params, Params) else Params().vehicle
    need = MOTOR_ORDER_FRAME[opts.motor_order]
    if need is not None and vehicle.frame != need:
        raise ExportError(f"motor_order = {opts.motor_order!r} is an order of the {need!r} frame's "
                          f"rotors; the vehicle's frame is {vehicle.frame!r}")
    gains, config, theta = _params_of(params, opts.controller, opts.omega_d, opts.attitude_law)
    exponents = gains.exponents()
    cname = f"{opts.prefix}_ctrl_casadi"
    structure = LoopStructure.of(replace(params if isinstance(params, Params) else Params(),
                                         config=config), opts.controller)
    f = controller_function(structure, name=cname)
    params_fn, step_fn = controller_split(structure, name=cname)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)

    raw_c, c_src, c_hdr = _generate_casadi([step_fn, params_fn], opts.precision, cname)
    leftover = postprocess.double_math_calls(c_src) if opts.precision == "float" else []
    if leftover:
        raise ExportError(f"float export still calls double functions {leftover}")

    model_sha = _sha256(step_fn.serialize() + params_fn.serialize())
    subs = _substitutions(opts, step_fn, params_fn, theta, exponents, model_sha, vehicle)
    files = {
        f"{cname}.c": c_src,
        f"{cname}.h": c_hdr,
        f"{opts.prefix}_ctrl.h": Template((TEMPLATES / "ctrl.h.in").read_text()).substitute(subs),
        f"{opts.prefix}_ctrl.c": Template((TEMPLATES / "ctrl.c.in").read_text()).substitute(subs),
    }
    for name, text in files.items():
        (out_dir / name).write_text(text)

    inputs = {
        "format_version": FORMAT_VERSION,
        "options": {**opts.__dict__},
        "casadi_version": ca.__version__,
        "quadsym_version": quadsym.__version__,
        "codegen_options": codegen_options(opts.precision),
        "exponents": list(exponents),
        "exact_floor": config.exact_floor,
        "hysteresis_band": config.hysteresis_band,
        "quaternion_norm_tolerance": QUATERNION_NORM_TOLERANCE,
        "theta": {n: float(v) for n, v in zip(CONTROLLER_THETA_NAMES, theta)},
        "model_sha256": model_sha,
        "casadi_c_sha256": _sha256(raw_c),
        "templates_sha256": {p.name: _sha256(p.read_bytes()) for p in sorted(TEMPLATES.iterdir())},
        "postprocess_sha256": _sha256(Path(postprocess.__file__).read_bytes()),
        "plausible_sha256": {Path(m.__file__).name: _sha256(Path(m.__file__).read_bytes())
                             for m in (quadsym.plausible, plausible_c)},
    }
    manifest = {
        "generator": "quadsym export-c",
        "abi_tag": subs["abi_tag"],
        "inputs_sha256": _sha256(json.dumps(inputs, sort_keys=True)),
        "inputs": inputs,
        "function": {"name": cname, "n_instructions": step_fn.n_instructions(),
                     "sz_w": step_fn.sz_w(), "sz_iw": step_fn.sz_iw(),
                     "sz_arg": step_fn.sz_arg(), "sz_res": step_fn.sz_res()},
        "params_function": {"name": params_fn.name(), "n_derived": params_fn.size1_out(0),
                            "n_instructions": params_fn.n_instructions()},
        "layout": {"state": list(layout.STATE_NAMES), "ref": list(layout.REF_NAMES),
                   "rotor": list(layout.ROTOR_NAMES), "mem": list(layout.MEM_NAMES),
                   "aux": list(layout.AUX_NAMES), "params": list(CONTROLLER_THETA_NAMES)},
        "files": {name: _sha256(text) for name, text in sorted(files.items())},
    }
    exp = Export(out_dir, opts, manifest, theta, f)
    if vectors:
        from .vectors import write_vectors
        write_vectors(out_dir / "test_vectors.txt", exp, params=params)
        manifest["files_not_hashed"] = {
            "test_vectors.txt": "reference outputs of the Python reference (libm-dependent in "
                                "the last bits); compared numerically by the drift test"}
    (out_dir / "manifest.json").write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    return exp


def load_export(out_dir):
    """An :class:`Export` for a directory written by :func:`export_c` (reads the manifest).

    Parameters
    ----------
    out_dir : path
        A directory holding the ``manifest.json`` of an export.

    Returns
    -------
    Export
        Its options, manifest and parameters, and the reference CasADi function rebuilt
        from the recorded exponents, Omega_d mode and attitude law.
    """
    out_dir = Path(out_dir)
    man = json.loads((out_dir / "manifest.json").read_text())
    opts = ExportOptions(**man["inputs"]["options"])
    inputs = man["inputs"]
    theta = np.array([inputs["theta"][n] for n in CONTROLLER_THETA_NAMES])
    structure = LoopStructure(tuple(inputs["exponents"]), opts.omega_d, inputs["exact_floor"],
                              attitude_law=opts.attitude_law,
                              hysteresis_band=inputs.get("hysteresis_band",
                                                         ControllerConfig.hysteresis_band))
    f = controller_function(structure, name=man["function"]["name"])
    return Export(out_dir, opts, man, theta, f)


def rotor_doc(vehicle, motor_order):
    """The header's table of which output is which rotor (position, spin, quadsym index).

    Parameters
    ----------
    vehicle : quadsym.Vehicle
        The vehicle (its frame and arm d).
    motor_order : str
        One of :data:`MOTOR_ORDERS`.

    Returns
    -------
    str
        Comment lines (`` *  ...``), one per output.
    """
    rows = vehicle.rotor_table()
    lines = [f" * Rotors ({vehicle.frame!r} frame, arm d = {vehicle.d:.6g} m; body x forward, "
             f"y right, z down;", f" * output order {motor_order!r}; spin seen from above):"]
    for j, i in enumerate(MOTOR_ORDERS[motor_order]):
        r = rows[i]
        lines.append(f" *   rotor_speed[{j}] = quadsym rotor {r['index']}: {r['position']:<11} "
                     f"(x = {r['x']:+.4f} m, y = {r['y']:+.4f} m), {r['spin']}")
    return "\n".join(lines)


def _substitutions(opts, f, params_fn, theta, exponents, model_sha, vehicle):
    P, pre, prec = opts.prefix.upper(), opts.prefix, opts.precision
    real = "float" if prec == "float" else "double"
    width = max(len(n) for n in CONTROLLER_THETA_NAMES)
    fields, defaults, pack = [], [], []
    for i, (n, v) in enumerate(zip(CONTROLLER_THETA_NAMES, theta)):
        unit, doc = PARAM_DOC[n]
        fields.append(f"  {pre}_real {n + ';':<{width + 1}}  /* {unit}: {doc} */")
        defaults.append(f"  .{n:<{width}} = {_literal(v, prec)},")
        pack.append(f"  theta[{i}] = p->{n};")
    aux_doc = "".join(f"   *   [{i}] {n}\n" for i, n in enumerate(layout.AUX_NAMES))
    tol = QUATERNION_NORM_TOLERANCE
    iq = layout.Q.start
    lit = lambda v: _literal(v, prec)        # noqa: E731
    return dict(
        prefix=pre, PREFIX=P, precision=prec, real=real, omega_d=opts.omega_d,
        controller_long={"ft": "finite-time (16), (32)", "pd": "PD baseline (Remark 3)"}[opts.controller],
        quadsym_version=quadsym.__version__, casadi_version=ca.__version__,
        alpha_1=repr(exponents[0]), alpha_2=repr(exponents[1]), r_2=repr(exponents[2]),
        r_3=repr(exponents[3]), model_sha256=model_sha,
        nx=layout.NX, nref=layout.NREF, nu=layout.NU, nmem=layout.NMEM, naux=layout.NAUX,
        nparams=len(CONTROLLER_THETA_NAMES), mem_names=", ".join(layout.MEM_NAMES),
        quat_tol_literal=_literal(tol, prec), qnorm2_min=_literal((1 - tol) ** 2, prec),
        qnorm2_max=_literal((1 + tol) ** 2, prec),
        param_fields="\n".join(fields), param_defaults="\n".join(defaults),
        param_pack="\n".join(pack), param_xmacro=" ".join(f"X({n})" for n in CONTROLLER_THETA_NAMES), aux_doc=aux_doc, zero=_literal(0.0, prec),
        range_checks=plausible_c.range_checks(lit), range_doc=plausible_c.range_doc(),
        mem_checks=plausible_c.memory_checks(lit), mem_doc=plausible_c.memory_doc(),
        mem_rate_bound=plausible_c.memory_rate_bound(lit),
        sz_arg=f.sz_arg(), sz_res=f.sz_res(), sz_iw=f.sz_iw(), sz_w=f.sz_w(),
        nderived=params_fn.size1_out(0), abi_tag=abi_tag(prec, params_fn.size1_out(0)),
        uint="uint32_t" if prec == "float" else "uint64_t",
        exp_mask="UINT32_C(0x7F800000)" if prec == "float" else "UINT64_C(0x7FF0000000000000)",
        exp_lsb="UINT32_C(0x00800000)" if prec == "float" else "UINT64_C(0x0010000000000000)",
        sign_bit="UINT32_C(0x80000000)" if prec == "float" else "UINT64_C(0x8000000000000000)",
        iq=iq, iq1=iq + 1, iq2=iq + 2, iq3=iq + 3,
        rotor_doc=rotor_doc(vehicle, opts.motor_order), motor_order=opts.motor_order,
        motor_map=", ".join(str(i) for i in MOTOR_ORDERS[opts.motor_order]),
    )
