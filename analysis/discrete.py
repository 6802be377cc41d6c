"""The sampled closed loop as flown, linearized at hover: one period of the loop as a map.

The simulator, the C export and the campaign fly the controller at ``rate_hz`` with its
memory (the command filter's q_f, w_f in the default ``"filter"`` mode; the previous q_d
and Omega_d in ``"backward"``), the rotor speeds held over the period (ZOH) and the plant
integrated by RK4.  One period is the map

    (x_k, mem_k) -> (x_{k+1}, mem_{k+1})      (:func:`quadsym.horizon.closed_loop_step`)

whose Jacobian at hover (CasADi AD of the very expression the simulator compiles) is the
discrete-time closed loop ``s_{k+1} = A_d s_k``, dt = h = 1/rate_hz.

Coordinates: the plant's minimal 12-state ``z = (p, v, dq_v, Omega)``, the quaternion as
q = q_h (x) (``sqrt(1 - |dq_v|^2)``, dq_v) around the hover attitude q_h (yaw psi_d); the
memory's quaternion likewise around its own hover value, plus its three rates.  The
memory's ``init`` counter is constant once the loop runs (it only selects start-up
branches) and is not a state.  Modes whose memory does not feed back (``exact``,
``plant``, ``zero``: the memory is written but never read after start-up) have the
12 plant states only.

Only the PD baseline (exponents 1, Remark 3) has a Jacobian at hover: the finite-time
laws' sig^a with a < 1 has an unbounded slope at 0 (see :mod:`quadsym_analysis.linearize`).
"""
from dataclasses import replace

import casadi as ca
import control
import numpy as np

from quadsym import layout
from quadsym import quaternion as quat
from quadsym.params import FILTER_MODE, FILTER_WN_H_MAX, NO_DISTURBANCE, ParameterError, Params
from quadsym.theta import controller_theta, plant_theta
from quadsym.horizon import closed_loop_step
from quadsym.structure import LoopStructure

PLANT_STATE_NAMES = ("x", "y", "z", "vx", "vy", "vz", "q1", "q2", "q3", "wx", "wy", "wz")
MEMORY_STATE_NAMES = ("mq1", "mq2", "mq3", "mw1", "mw2", "mw3")
#: The motor speeds (offsets from hover, rad/s), states when ``Vehicle.motor_tau > 0``.
MOTOR_STATE_NAMES = ("wm1", "wm2", "wm3", "wm4")
#: The Omega_d modes whose memory feeds back into the next sample.
MODES_WITH_MEMORY = ("filter", "backward")
#: Default rate scan (Hz) of :func:`rate_scan`.
SCAN_RATES_HZ = (2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 15.0, 20.0, 30.0, 50.0, 60.0, 70.0, 80.0,
                 100.0, 200.0, 500.0, 1000.0, 2000.0, 4000.0)


def _config(params, omega_d, rate_hz):
    """The configuration at ``rate_hz``; in modes without the command filter its (unused)
    bandwidth is lowered to the largest the rate allows, so that low rates can be scanned."""
    cfg = params.config
    mode = cfg.omega_d if omega_d is None else omega_d
    rate = cfg.rate_hz if rate_hz is None else float(rate_hz)
    wn = cfg.filter_wn
    if mode != FILTER_MODE:
        wn = min(wn, 0.999 * FILTER_WN_H_MAX * rate)
    return replace(cfg, omega_d=mode, rate_hz=rate, filter_wn=wn)


def _chart(q_ref, dv):
    """q_ref (x) (``sqrt(1 - |dv|^2)``, dv): the unit quaternion near q_ref with vector part dv."""
    return quat.multiply(ca.DM(q_ref), ca.vertcat(ca.sqrt(1.0 - ca.dot(dv, dv)), dv))


def _unchart(q_ref, q):
    """Vector part of conj(q_ref) (x) q, with the sign that makes its scalar part >= 0."""
    d = quat.multiply(quat.conjugate(ca.DM(q_ref)), q)
    return ca.if_else(d[0] >= 0, 1.0, -1.0) * d[1:4]


#: The controller these functions default to: the PD of Remark 3 is the only one with a
#: Jacobian at hover (the finite-time law's is unbounded there, :mod:`quadsym_analysis.linearize`),
#: so the as-flown loop's eigenvalues and margins are its.  (``quadsym linearize`` defaults to
#: the finite-time controller and still reports this block for the PD.)
LINEARIZABLE = "pd"


class SampledLoop:
    """The one-period map of the loop as flown, its hover equilibrium and its Jacobian.

    Parameters
    ----------
    params : quadsym.Params, optional
        Vehicle, gains, configuration and scenario (default ``Params()``).
    controller : "pd" (default) or "ft"
        The controller whose gains are flown (only "pd" has a Jacobian at hover).
    omega_d : str, optional
        Omega_d mode (default ``params.config.omega_d``, the simulator's default).
    rate_hz : float, optional
        Controller rate in Hz (default ``params.config.rate_hz``).
    """

    def __init__(self, params=None, controller=LINEARIZABLE, omega_d=None, rate_hz=None):
        self.params = Params() if params is None else params
        if not isinstance(self.params, Params):
            raise ParameterError(f"params = {params!r} must be a quadsym.Params")
        self.controller = controller
        self.gains = self.params.gains_for(controller)
        self.config = _config(self.params, omega_d, rate_hz)
        self.h = self.config.h
        self.omega_d = self.config.omega_d
        self.has_memory = self.omega_d in MODES_WITH_MEMORY
        scen = replace(self.params.scenario, disturbance=NO_DISTURBANCE)
        #: the motor lag of Vehicle.motor_tau: 4 more plant states (the motor speeds)
        self.motor_lag = self.params.vehicle.motor_tau > 0
        self.nx = layout.NX + (layout.NU if self.motor_lag else 0)
        self.structure = LoopStructure.of(replace(self.params, config=self.config), controller,
                                          disturbance=False, motor_lag=self.motor_lag)
        step, cl_params = closed_loop_step(self.structure)
        thc = controller_theta(self.params.vehicle, self.gains, self.config)
        phi = np.array(cl_params(thc, plant_theta(self.params.vehicle, scen))).ravel()
        x, mem = ca.SX.sym("x", self.nx), ca.SX.sym("mem", layout.NMEM)
        x_next, mem_next, y = step(x, mem, 0.0, ca.DM.zeros(layout.NREF), phi)
        #: the full map (x, mem) -> (x_next, mem_next, w) at reference 0 (hover at the origin)
        self.step = ca.Function("one_period", [x, mem], [x_next, mem_next, y[:layout.NU]],
                                ["x", "mem"], ["x_next", "mem_next", "w"])
        self.x_hover, self.mem_hover = self._equilibrium()
        self.state_names = (PLANT_STATE_NAMES + (MOTOR_STATE_NAMES if self.motor_lag else ())
                            + (MEMORY_STATE_NAMES if self.has_memory else ()))
        s = ca.SX.sym("s", len(self.state_names))
        xs, ms = self.full(s)
        xn, mn, w = self.step(xs, ms)
        s_next = self.minimal(xn, mn)
        #: minimal coordinates: s -> (s_next, w); A_d = ds_next/ds, K = dw/ds
        self.map = ca.Function("one_period_minimal", [s], [s_next, w])
        self.jacobian = ca.Function("one_period_jacobian", [s],
                                    [ca.jacobian(s_next, s), ca.jacobian(w, s)])

    # -- coordinates ---------------------------------------------------------------
    def full(self, s):
        """(x, mem) from minimal coordinates ``s`` (an SX/DM column).

        Parameters
        ----------
        s : casadi.SX or casadi.DM
            Minimal coordinates (12, or 18 with memory): p (m), v (m/s), dq_v, Omega (rad/s)
            [, the motor speeds' offsets from hover (rad/s) with a motor lag] and the
            memory's dq_v and rates (rad/s).

        Returns
        -------
        tuple
            (x, mem): the simulator's full state and memory.
        """
        qh = self.x_hover[layout.Q]
        x = ca.vertcat(s[0:6], _chart(qh, s[6:9]), s[9:12])
        i = 12
        if self.motor_lag:
            x = ca.vertcat(x, ca.DM(self.x_hover[layout.NX:]) + s[i:i + layout.NU])
            i += layout.NU
        if not self.has_memory:
            return x, ca.DM(self.mem_hover)
        m = self.mem_hover
        # the memory past the filter's (the hybrid law's lifted quaternion) is held at its
        # hover value: it only selects between q and -q, a choice constant near hover
        mem = ca.vertcat(m[0], _chart(m[1:5], s[i:i + 3]), s[i + 3:i + 6], ca.DM(m[8:]))
        return x, mem

    def minimal(self, x, mem):
        """Minimal coordinates of (x, mem).

        Parameters
        ----------
        x : casadi.SX or casadi.DM
            Full 13-state (p in m, v in m/s, q, Omega in rad/s).
        mem : casadi.SX or casadi.DM
            The controller memory (layout.NMEM entries).

        Returns
        -------
        casadi.SX or casadi.DM
            The minimal coordinates s.
        """
        qh = self.x_hover[layout.Q]
        parts = [x[0:6], _unchart(qh, x[6:10]), x[10:13]]
        if self.motor_lag:
            parts.append(x[layout.NX:] - ca.DM(self.x_hover[layout.NX:]))
        if self.has_memory:
            parts += [_unchart(self.mem_hover[1:5], mem[1:5]), mem[5:8]]
        return ca.vertcat(*parts)

    # -- equilibrium ---------------------------------------------------------------
    def _equilibrium(self):
        psi = self.gains.psi_d
        qh = np.array([np.cos(psi / 2), 0.0, 0.0, np.sin(psi / 2)])
        x = np.concatenate([np.zeros(6), qh, np.zeros(3)])
        if self.motor_lag:       # the motors at the hover speed
            x = np.concatenate([x, np.full(layout.NU, self.params.vehicle.hover_rotor_speed)])
        mem = np.zeros(layout.NMEM)
        # the memory's fixed point with the vehicle held at hover (a stable filter or a
        # two-sample difference: it converges), then checked as a fixed point of the map
        for _ in range(int(20.0 / self.h) + 10):
            _, m_next, _ = self.step(x, mem)
            m_next = np.array(m_next).ravel()
            if np.array_equal(m_next, mem):
                break
            mem = m_next
        xn, mn, _ = self.step(x, mem)
        res = max(np.max(np.abs(np.array(xn).ravel() - x)), np.max(np.abs(np.array(mn).ravel() - mem)))
        if not res < 1e-9:
            raise RuntimeError(f"hover is not a fixed point of the {self.omega_d} loop at "
                               f"{self.config.rate_hz:g} Hz: residual {res:.3g}")
        return x, mem

    # -- results -------------------------------------------------------------------
    def matrices(self):
        """(A_d, K): ds_{k+1}/ds_k and dw_k/ds_k at hover (numpy).

        Returns
        -------
        tuple of numpy.ndarray
            (A_d, K): the one-period Jacobian and the rotor-speed gain (rad/s per unit of s).

        Raises
        ------
        quadsym.params.ParameterError
            If the Jacobian at hover is not finite (finite-time controller).
        """
        A, K = self.jacobian(np.zeros(len(self.state_names)))
        A, K = np.array(A), np.array(K)
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(K))):
            raise ParameterError(
                f"controller = {self.controller!r}: the one-period map has no finite Jacobian at "
                "hover (sig^a with a < 1 has an unbounded slope at 0); linearize the PD loop")
        return A, K

    def state_space(self):
        """The closed loop ``s_{k+1} = A_d s_k`` as a discrete ``control.StateSpace`` (dt = h)
        with named states; its outputs are the states.

        Returns
        -------
        control.StateSpace
            Discrete closed loop with dt = h (s).
        """
        A, _ = self.matrices()
        n = A.shape[0]
        return control.ss(A, np.zeros((n, 0)), np.eye(n), np.zeros((n, 0)), dt=self.h,
                          states=list(self.state_names), outputs=list(self.state_names),
                          name=f"{self.controller}_{self.omega_d}_closed_loop")

    def eigenvalues(self):
        """Eigenvalues of A_d, the discrete closed loop at hover.

        Returns
        -------
        numpy.ndarray
            The eigenvalues z (complex; stable iff all ``|z| < 1``).
        """
        return np.linalg.eigvals(self.matrices()[0])


def plant_at_hover(params=None, rate_hz=None):
    """The plant at hover, rotor speeds in, minimal state out, as ``control.StateSpace``
    (with ``Vehicle.motor_tau > 0`` the motor speeds' offsets from hover are 4 more states).

    Returns ``(continuous, discrete)``: the continuous linearization (3), (7) and the map
    of one RK4 period with the rotor speeds held (ZOH), dt = h, as the simulator integrates.

    Parameters
    ----------
    params : quadsym.Params or None
        Vehicle and scenario (default ``Params()``).
    rate_hz : float or None
        Controller rate fixing the ZOH period h = 1/rate_hz (Hz); None uses
        ``params.config.rate_hz``.

    Returns
    -------
    tuple of control.StateSpace
        (continuous, discrete) plant, rotor speeds (rad/s) in, minimal state out.
    """
    from .linearize import hover_linearization, with_motor_lag
    params = Params() if params is None else params
    cfg = _config(params, None, rate_hz)
    A, B, wh = hover_linearization(params)
    tau = params.vehicle.motor_tau
    names = list(PLANT_STATE_NAMES) + (list(MOTOR_STATE_NAMES) if tau > 0 else [])
    n = len(names)
    if tau > 0:      # the motor speeds are states: d w_m/dt = (w_cmd - w_m)/tau
        A, B = with_motor_lag(A, B, tau)
    cont = control.ss(A, B, np.eye(n), np.zeros((n, 4)), states=names,
                      inputs=list(layout.ROTOR_NAMES), outputs=names, name="plant")
    thp = plant_theta(params.vehicle, replace(params.scenario, disturbance=NO_DISTURBANCE))
    z, w = ca.SX.sym("z", n), ca.SX.sym("w", 4)
    qh = np.array([1.0, 0.0, 0.0, 0.0])
    x = ca.vertcat(z[0:6], _chart(qh, z[6:9]), z[9:12])
    if tau > 0:
        from quadsym.closed_loop import lagged_plant_step_function
        xn, w_end = lagged_plant_step_function(False)(x, wh + z[12:16], w, 0.0, cfg.h, thp)
    else:
        from quadsym.integrators import plant_step_function
        xn = plant_step_function("rk4", 1, None, False)(x, w, 0.0, cfg.h, thp)
    zn = ca.vertcat(xn[0:6], _unchart(qh, xn[6:10]), xn[10:13])
    if tau > 0:
        zn = ca.vertcat(zn, w_end - wh)
    Ad, Bd = ca.Function("plant_period", [z, w], [ca.jacobian(zn, z), ca.jacobian(zn, w)])(
        np.zeros(n), np.full(4, wh))
    disc = control.ss(np.array(Ad), np.array(Bd), np.eye(n), np.zeros((n, 4)), dt=cfg.h,
                      states=names, inputs=list(layout.ROTOR_NAMES), outputs=names,
                      name="plant_zoh")
    return cont, disc


def damping(z, h):
    """Natural frequency (rad/s) and damping of discrete eigenvalues ``z`` (s = log(z)/h).

    Parameters
    ----------
    z : array_like
        Discrete-time eigenvalues (complex).
    h : float
        Sampling period (s).

    Returns
    -------
    tuple of numpy.ndarray
        (s, wn, zeta): continuous equivalents s = log(z)/h (1/s), natural frequencies
        (rad/s) and damping ratios (dimensionless).
    """
    s = np.log(np.asarray(z, complex)) / h
    wn = np.abs(s)
    zeta = np.where(wn > 0, -s.real / np.where(wn > 0, wn, 1.0), 1.0)
    return s, wn, zeta


def loop_margins(loop):
    """Margins of the discrete loop broken at each generalised input (T, tau1..3).

    The rotor speeds are w = w_h + dw/d(T, tau) u (the inverse of (10) at hover), so the
    controller's rotor command is mapped back to u; L_j(z) = -K_j (zI - A_d,j)^-1 B_j with
    the other three channels closed, A_d,j the open-at-j loop.  Returns a list of dicts
    with the loop as a discrete ``control.StateSpace`` (``ss``, dt = h), its frequency
    response (``frd``) and python-control's ``margin`` figures.

    Parameters
    ----------
    loop : SampledLoop
        The sampled loop (PD controller) at hover.

    Returns
    -------
    list of dict
        Per channel: ``channel``, ``input``, ``ss``, ``frd``, ``gain_margin``,
        ``phase_margin_deg`` (deg), ``gain_crossover_rad_s`` and ``phase_crossover_rad_s``
        (rad/s), and the figures of :func:`quadsym_analysis.linearize.margin_figures`.
    """
    from .linearize import CHANNELS, GENERALISED_INPUT_NAMES, input_map, margin_figures
    A, K = loop.matrices()
    _, disc = plant_at_hover(loop.params, loop.config.rate_hz)
    n = A.shape[0]
    # split A = A_open + B_u K_u, with u the generalised inputs
    Winv = np.linalg.inv(input_map(loop.params))            # d(T, tau)/dw
    Ku = Winv @ K                                           # du/ds
    Bw = np.zeros((n, 4))
    Bw[:disc.nstates] = disc.B          # the plant's (and its motors') response to dw
    Bu = Bw @ input_map(loop.params)                        # ... to du
    A_open = A - Bu @ Ku
    # frequency response evaluated from the state space (a 12th-order polynomial in z near
    # z = 1 is too ill-conditioned for ss2tf/minreal), up to the Nyquist frequency
    omega = np.logspace(-2, np.log10(np.pi / loop.h), 2000)[:-1]
    zs = np.exp(1j * omega * loop.h)
    out = []
    for name, j in CHANNELS:
        others = [k for k in range(4) if k != j]
        Aj = A_open + Bu[:, others] @ Ku[others, :]
        sys = control.ss(Aj, Bu[:, [j]], -Ku[[j], :], 0, dt=loop.h)
        resp = np.array([(-Ku[[j], :] @ np.linalg.solve(zk * np.eye(n) - Aj, Bu[:, [j]]))[0, 0]
                         for zk in zs])
        frd = control.frd(resp, omega, dt=loop.h)
        gm, pm, wcg, wcp = control.margin(frd)
        out.append(dict(channel=name, input=GENERALISED_INPUT_NAMES[j], ss=sys, frd=frd,
                        gain_margin=float(gm), phase_margin_deg=float(pm),
                        gain_crossover_rad_s=float(wcp), phase_crossover_rad_s=float(wcg),
                        **margin_figures(resp, omega, float(gm), float(pm), float(wcp))))
    return out


def rate_scan(params=None, controller=LINEARIZABLE, omega_d=None, rates_hz=SCAN_RATES_HZ):
    """Spectral radius of the sampled loop at hover for each rate; the lowest stable rate.

    Returns ``(rows, lowest_stable_rate_hz)``: rows of ``{"rate_hz", "spectral_radius"}``
    and the lowest scanned rate from which every higher scanned rate is stable (None if
    the highest is not).  A rate the configuration does not allow (the command filter
    needs filter_wn h <= 0.2) has ``spectral_radius`` None and the rule in ``"skipped"``.

    Parameters
    ----------
    params : quadsym.Params or None
        Vehicle, gains and configuration (default ``Params()``).
    controller : str
        "pd" or "ft".
    omega_d : str or None
        Omega_d mode; None uses the configuration's.
    rates_hz : sequence of float
        Controller rates to scan (Hz).

    Returns
    -------
    tuple
        (rows, lowest_stable_rate_hz), the rate in Hz or None.
    """
    rows = []
    for r in sorted(rates_hz):
        try:
            loop = SampledLoop(params, controller, omega_d, rate_hz=r)
        except ParameterError as exc:
            rows.append(dict(rate_hz=float(r), spectral_radius=None, skipped=str(exc)))
            continue
        rows.append(dict(rate_hz=float(r), spectral_radius=float(np.max(np.abs(loop.eigenvalues())))))
    lowest = None
    for row in reversed(rows):
        if row["spectral_radius"] is not None and row["spectral_radius"] < 1.0:
            lowest = row["rate_hz"]
        else:
            break
    return rows, lowest


#: Tolerance of :func:`stability_boundary`'s bisection on the rate, Hz.
BOUNDARY_TOL_HZ = 0.1


def stability_boundary(params=None, controller=LINEARIZABLE, omega_d=None, rows=None,
                       tol_hz=BOUNDARY_TOL_HZ):
    """The lowest rate from which the sampled loop at hover is stable, and what binds there.

    The rate scan (:func:`rate_scan`, or ``rows``) brackets it: the lowest stable scanned
    rate above the highest scanned rate that is not.  In the command-filter mode a rate
    below filter_wn / FILTER_WN_H_MAX is not allowed at all (the filter's validity rule
    filter_wn h <= 0.2); if the loop is stable at that rate, the rule binds and it is the
    answer.  Otherwise the bracket is bisected on the rate to ``tol_hz``.

    Parameters
    ----------
    params : quadsym.Params or None
        Vehicle, gains and configuration (default ``Params()``).
    controller : str
        "pd" or "ft".
    omega_d : str or None
        Omega_d mode; None uses the configuration's.
    rows : list of dict, optional
        Rows of :func:`rate_scan` already computed.
    tol_hz : float
        Width of the final bracket, Hz (> 0).

    Returns
    -------
    dict
        ``rate_hz`` (the lowest stable rate found, Hz; None when even the highest scanned
        rate is unstable), ``binds`` ("loop stability", "filter validity rule filter_wn h
        <= 0.2" or None), ``spectral_radius`` there, ``unstable_below_hz`` (the bracket's
        lower end, Hz, None when the filter rule binds) and ``tolerance_hz``.
    """
    params = Params() if params is None else params
    if rows is None:
        rows, _ = rate_scan(params, controller, omega_d)
    mode = params.config.omega_d if omega_d is None else omega_d

    def radius(r):
        try:
            return float(np.max(np.abs(SampledLoop(params, controller, mode, rate_hz=r).eigenvalues())))
        except ParameterError:
            return None                         # the rate is not allowed

    ok = [r["spectral_radius"] is not None and r["spectral_radius"] < 1.0 for r in rows]
    if not rows or not ok[-1]:
        return dict(rate_hz=None, binds=None, spectral_radius=None, unstable_below_hz=None,
                    tolerance_hz=tol_hz)
    k = len(ok) - 1
    while k > 0 and ok[k - 1]:
        k -= 1
    hi, rho_hi = rows[k]["rate_hz"], rows[k]["spectral_radius"]
    if k == 0:                                  # stable over the whole scan
        return dict(rate_hz=hi, binds=None, spectral_radius=rho_hi,
                    unstable_below_hz=None, tolerance_hz=tol_hz)
    lo = rows[k - 1]["rate_hz"]
    if mode == FILTER_MODE:
        r_min = params.config.filter_wn / FILTER_WN_H_MAX
        if lo < r_min <= hi:
            rho = radius(r_min)
            if rho is None:                     # rounding at the edge: just above it
                r_min = float(np.nextafter(r_min, np.inf))
                rho = radius(r_min)
            if rho is not None and rho < 1.0:
                return dict(rate_hz=r_min, binds="filter validity rule filter_wn h <= 0.2",
                            spectral_radius=rho, unstable_below_hz=None, tolerance_hz=tol_hz)
            lo = r_min
    while hi - lo > tol_hz:
        mid = 0.5 * (lo + hi)
        rho = radius(mid)
        if rho is not None and rho < 1.0:
            hi, rho_hi = mid, rho
        else:
            lo = mid
    return dict(rate_hz=hi, binds="loop stability", spectral_radius=rho_hi,
                unstable_below_hz=lo, tolerance_hz=tol_hz)


def _pairs(z):
    return [[float(np.real(v)), float(np.imag(v))] for v in z]


def discrete_report(params=None, controller=LINEARIZABLE, omega_d=None, rate_hz=None,
                    rates_hz=SCAN_RATES_HZ):
    """The ``discrete`` block of linearize.json (see docs/analysis.md) and the python-control objects.

    Returns ``(block, objects)``; ``objects`` holds ``closed_loop`` (discrete StateSpace),
    ``plant`` / ``plant_zoh`` and ``loops`` (margins, with transfer functions).

    Parameters
    ----------
    params : quadsym.Params or None
        Vehicle, gains and configuration (default ``Params()``).
    controller : str
        "pd" or "ft".
    omega_d : str or None
        Omega_d mode; None uses the configuration's.
    rate_hz : float or None
        Controller rate (Hz); None uses the configuration's.
    rates_hz : sequence of float
        Controller rates of the rate scan (Hz).

    Returns
    -------
    tuple
        (block dict, objects dict).
    """
    loop = SampledLoop(params, controller, omega_d, rate_hz)
    z = loop.eigenvalues()
    order = np.argsort(-np.abs(z), kind="stable")
    z = z[order]
    s, wn, zeta = damping(z, loop.h)
    rows, lowest = rate_scan(loop.params, controller, loop.omega_d, rates_hz)
    loops = loop_margins(loop)
    cont, disc = plant_at_hover(loop.params, loop.config.rate_hz)
    block = dict(
        rate_hz=loop.config.rate_hz, omega_d_mode=loop.omega_d, controller=controller,
        state_names=list(loop.state_names), eigenvalues_z=_pairs(z),
        abs_z=[float(v) for v in np.abs(z)], spectral_radius=float(np.max(np.abs(z))),
        continuous_equivalent=_pairs(s), natural_frequency_rad_s=[float(v) for v in wn],
        damping=[float(v) for v in zeta], stable=bool(np.max(np.abs(z)) < 1.0),
        rate_scan=rows, lowest_stable_rate_hz=lowest,
        stability_boundary=stability_boundary(loop.params, controller, loop.omega_d, rows),
        loops=[{k: v for k, v in lp.items() if k not in ("ss", "frd")} for lp in loops])
    return block, dict(closed_loop=loop.state_space(), plant=cont, plant_zoh=disc, loops=loops,
                       loop=loop)
