"""The plant's Python twin: the generated model evaluated from Python (compiled C or pure Python).

Controllers and the linear analysis call this, never the FMU.  Two backends evaluate the very
same generated expressions: ``"c"`` (the generated C compiled into a shared library, called
through ctypes with preallocated buffers; microseconds per call) and ``"python"`` (the
generated pure-Python module; slow, but needs no compiler and serves as a cross-check).
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass, field, fields

import numpy as np

from fmus.plant.contract import N_Q  # the contract, not the sympy model: that costs a second at start-up
from fmus.plant.contract import PARAMETER_DEFAULTS as _D

__all__ = ["N_Q", "PlantParams", "PlantTwin", "mode_frequencies"]


_ARRAY_PARAMETERS = ("I_platform", "d_joint")


@dataclass(frozen=True)
class PlantParams:
    """Physical parameters of the plant (defaults: Section V.A of the paper, from the FMU contract).

    The names are the plant FMU's parameter names.
    """

    L1: float = _D["L1"]
    L2: float = _D["L2"]
    L3: float = _D["L3"]
    m_cable1: float = _D["m_cable1"]
    m_cable2: float = _D["m_cable2"]
    m_cable3: float = _D["m_cable3"]
    m_hook: float = _D["m_hook"]
    m_platform: float = _D["m_platform"]
    I_platform: tuple = tuple(_D["I_platform"])
    m_load: float = _D["m_load"]
    g: float = _D["g"]
    d_joint: tuple = field(default=(float(_D["d_joint"]),) * N_Q)

    @classmethod
    def from_mapping(cls, values=None) -> "PlantParams":
        """Build from a mapping of FMU parameter names (``I_platform[2]`` style accepted)."""
        values = dict(values or {})
        known = {f.name: f for f in fields(cls)}
        kwargs, arrays = {}, {}
        for key, val in values.items():
            base, _, idx = key.partition("[")
            if base not in known:
                raise KeyError(f"unknown plant parameter {key!r}; expected one of {sorted(known)}")
            if idx:
                arrays.setdefault(base, {})[int(idx.rstrip("]")) - 1] = float(val)
            elif base in _ARRAY_PARAMETERS:
                kwargs[base] = tuple(float(v) for v in val)
            else:
                kwargs[base] = float(val)
        for base, items in arrays.items():
            cur = list(kwargs.get(base, getattr(cls(), base)))
            for i, v in items.items():
                cur[i] = v
            kwargs[base] = tuple(cur)
        return cls(**kwargs)

    def vector(self) -> np.ndarray:
        """The generated functions' parameter vector ``p`` (order: ``model.PARAMETER_NAMES``)."""
        return np.array(
            [
                self.L1,
                self.L2,
                self.L3,
                self.m_cable1,
                self.m_cable2,
                self.m_cable3,
                self.m_hook,
                self.m_platform,
                *self.I_platform,
                self.m_load,
            ],
            dtype=float,
        )


_ZERO3 = (0.0, 0.0, 0.0)


class _PyBackend:
    def __init__(self):
        from fmus.plant.generated import plant_model as gen

        self.gen = gen

    def dynamics(self, q, qd, p, ge):
        return [np.asarray(a) for a in self.gen.dynamics(q, qd, p, ge)]

    def forward(self, q, qd, p, ge, u, fwp, fwl, damping):
        """qdd by numpy's solve of the generated M (a second route to the C Cholesky)."""
        M, h, J, Jp, Jl = self.dynamics(q, qd, p, ge)
        tau = (
            J.reshape(3, N_Q).T @ np.asarray(u, float)
            + Jp.reshape(3, N_Q).T @ np.asarray(fwp, float)
            + Jl.reshape(3, N_Q).T @ np.asarray(fwl, float)
            - damping * np.asarray(qd, float)
        )
        return np.linalg.solve(M.reshape(N_Q, N_Q), tau - h)

    def call(self, name, *args):
        return [np.asarray(a) for a in getattr(self.gen, name)(*args)]


class _CBackend:
    """Calls the compiled generated functions with preallocated input and output buffers."""

    def __init__(self):
        from fmus.build import twin_library
        from fmus.plant.generated.plant_model import SIGNATURES

        self.lib = ctypes.CDLL(str(twin_library("plant_model")))
        self.fns = {}
        for name, (in_sizes, out_sizes) in SIGNATURES.items():
            ins = [np.zeros(n) for n in in_sizes]
            outs = [np.zeros(n) for n in out_sizes]
            fn = getattr(self.lib, f"plant_model_{name}")
            fn.restype = None
            ptrs = [ctypes.c_void_p(b.ctypes.data) for b in ins + outs]
            self.fns[name] = (fn, ins, outs, ptrs)
        self._fd = None

    def call(self, name, *args):
        fn, ins, outs, ptrs = self.fns[name]
        for buf, arg in zip(ins, args):
            buf[:] = arg
        fn(*ptrs)
        return [b.copy() for b in outs]

    def dynamics(self, q, qd, p, ge):
        return self.call("dynamics", q, qd, p, ge)

    def forward(self, q, qd, p, ge, u, fwp, fwl, damping):
        """qdd from the compiled ``plant_forward_dynamics`` (Cholesky in C)."""
        if self._fd is None:
            fn = self.lib.plant_forward_dynamics
            fn.restype = ctypes.c_int
            ins = [np.zeros(n) for n in (N_Q, N_Q, len(p), 3, 3, 3, 3, N_Q, N_Q)]
            self._fd = (fn, ins, [ctypes.c_void_p(b.ctypes.data) for b in ins])
        fn, bufs, ptrs = self._fd
        for buf, arg in zip(bufs, (q, qd, p, ge, u, fwp, fwl, damping)):
            buf[:] = arg
        rc = fn(*ptrs)
        if rc != 0:
            raise np.linalg.LinAlgError(f"mass matrix not positive definite (pivot {rc}) at q={q}")
        return bufs[-1].copy()


class PlantTwin:
    """The plant model evaluated from Python.

    Parameters
    ----------
    params : PlantParams or mapping, optional
        Physical parameters (FMU parameter names); defaults from the paper.
    backend : {"c", "python"}
        ``"c"`` compiles the generated C on first use (gcc) and calls it via ctypes.

    Examples
    --------
    >>> tw = PlantTwin(backend="python")
    >>> tw.mass_matrix([0.0] * 7).shape
    (7, 7)
    >>> float(abs(tw.forward_dynamics([0.0] * 7, [0.0] * 7)).max())
    0.0
    """

    def __init__(self, params=None, backend: str = "c"):
        if isinstance(params, PlantParams):
            self.params = params
        else:
            self.params = PlantParams.from_mapping(params)
        if backend not in ("c", "python"):
            raise ValueError(f"backend must be 'c' or 'python', got {backend!r}")
        self.backend = backend
        self._b = _CBackend() if backend == "c" else _PyBackend()
        self.p = self.params.vector()
        self.damping = np.asarray(self.params.d_joint, dtype=float)
        self.g = float(self.params.g)
        self._g0 = np.array([0.0, 0.0, -self.g])

    def g_eff(self, a_suspension=_ZERO3) -> np.ndarray:
        """Effective gravity (0, 0, -g) - a_suspension, world axes."""
        if a_suspension is _ZERO3:
            return self._g0
        a = np.asarray(a_suspension, dtype=float)
        return np.array([-a[0], -a[1], -self.g - a[2]])

    def mass_matrix(self, q) -> np.ndarray:
        """M(q), 7x7."""
        return self._b.call("mass_matrix", q, self.p)[0].reshape(N_Q, N_Q)

    def bias(self, q, qd, a_suspension=_ZERO3) -> np.ndarray:
        """h = C(q, qd) qd + g(q) (gravity g_eff; joint damping not included)."""
        return self._b.call("bias", q, qd, self.p, self.g_eff(a_suspension))[0]

    def gravity(self, q, a_suspension=_ZERO3) -> np.ndarray:
        """g(q): the bias at zero velocity."""
        return self.bias(q, np.zeros(N_Q), a_suspension)

    def jacobian(self, q) -> np.ndarray:
        """J(q), 3x7: qd -> platform body-frame [v_x, v_y, omega_z]."""
        return self._b.call("jacobian", q, self.p)[0].reshape(3, N_Q)

    def point_jacobians(self, q):
        """(Jp, Jl): world-axes translational Jacobians of the platform COM and the load."""
        jp, jl = self._b.call("point_jacobians", q, self.p)
        return jp.reshape(3, N_Q), jl.reshape(3, N_Q)

    def dynamics_terms(self, q, qd, a_suspension=_ZERO3):
        """(M, h, J, Jp, Jl) in one evaluation (what the integrator uses)."""
        M, h, J, Jp, Jl = self._b.dynamics(q, qd, self.p, self.g_eff(a_suspension))
        return (M.reshape(N_Q, N_Q), h, J.reshape(3, N_Q), Jp.reshape(3, N_Q), Jl.reshape(3, N_Q))

    def generalized_force(self, q, qd, u=_ZERO3, F_wind_platform=_ZERO3, F_wind_load=_ZERO3, terms=None) -> np.ndarray:
        """tau = J^T u + Jp^T F_wind_platform + Jl^T F_wind_load - D qd."""
        _, _, J, Jp, Jl = terms if terms is not None else self.dynamics_terms(q, qd)
        return (
            J.T @ np.asarray(u, float)
            + Jp.T @ np.asarray(F_wind_platform, float)
            + Jl.T @ np.asarray(F_wind_load, float)
            - self.damping * np.asarray(qd, float)
        )

    def forward_dynamics(self, q, qd, u=_ZERO3, F_wind_platform=_ZERO3, F_wind_load=_ZERO3, a_suspension=_ZERO3):
        """qdd = M^-1 (tau - h), tau = J^T u + Jp^T F_wind_platform + Jl^T F_wind_load - D qd."""
        return self._b.forward(q, qd, self.p, self.g_eff(a_suspension), u, F_wind_platform, F_wind_load, self.damping)

    def kinematics(self, q, qd) -> dict:
        """Positions, platform Euler angles and velocities, load gyro, R2 and R3."""
        names = (
            "p_joint2",
            "p_platform",
            "p_load",
            "euler_platform",
            "v_platform_body",
            "omega_platform_body",
            "imu_load_gyro",
            "R_platform",
            "R_load",
        )
        vals = self._b.call("kinematics", q, qd, self.p)
        out = dict(zip(names, vals))
        out["R_platform"] = out["R_platform"].reshape(3, 3)
        out["R_load"] = out["R_load"].reshape(3, 3)
        return out

    def load_imu_acc(self, q, qd, qdd, a_suspension=_ZERO3) -> np.ndarray:
        """Specific force of the load in load axes (what an accelerometer on it reads)."""
        return self._b.call("load_imu_acc", q, qd, qdd, self.p, self.g_eff(a_suspension))[0]

    def energy(self, q, qd) -> float:
        """Total mechanical energy (kinetic + potential with gravity (0, 0, -g))."""
        return float(self._b.call("energy", q, qd, self.p, [self.g])[0][2])

    @property
    def m_total(self) -> float:
        """Mass of the whole hanging system: cables, hook, platform and load."""
        pr = self.params
        return float(pr.m_cable1 + pr.m_cable2 + pr.m_cable3 + pr.m_hook + pr.m_platform + pr.m_load)

    def suspension_force(
        self, q, qd, qdd, u=_ZERO3, F_wind_platform=_ZERO3, F_wind_load=_ZERO3, a_suspension=_ZERO3
    ) -> np.ndarray:
        """Force the cable exerts on the suspension point (on the crane), world axes.

        Newton's second law of the whole hanging system: ``sum_i m_i (g_eff - rdd_i) + R2 [F_x, F_y, 0]
        + F_wind_platform + F_wind_load``, ``rdd_i`` each centre of mass's acceleration relative to the
        suspension point at ``qdd``.  The plant FMU's output ``F_suspension``.

        Parameters
        ----------
        q, qd, qdd : array_like, shape (7,)
            Joint angles, rates and accelerations (``qdd`` from :meth:`forward_dynamics` with the
            same inputs, for the force of the actual motion).
        u, F_wind_platform, F_wind_load, a_suspension : array_like, shape (3,), optional
            The inputs as in :meth:`forward_dynamics`.

        Returns
        -------
        numpy.ndarray, shape (3,)
            The force [N]; at rest ``(0, 0, -m_total g)``.

        Examples
        --------
        >>> tw = PlantTwin(backend="python")
        >>> z = [0.0] * 7
        >>> bool(abs(tw.suspension_force(z, z, z)[2] + tw.m_total * tw.g) < 1e-12)
        True
        """
        ge = self.g_eff(a_suspension)
        return self._b.call("suspension_force", q, qd, qdd, self.p, ge, u, F_wind_platform, F_wind_load)[0]

    def momentum(self, q, qd) -> np.ndarray:
        """Linear momentum of the hanging system relative to the suspension point, world axes."""
        return self._b.call("momentum", q, qd, self.p)[0]

    def inertial_energy(self, q, qd, v_suspension=_ZERO3, z_suspension: float = 0.0) -> float:
        """Mechanical energy in the inertial (world) frame of a suspension point moving at ``v_suspension``.

        Every body's velocity is its velocity relative to the suspension point plus ``v_suspension``,
        and its height that relative to the suspension point plus ``z_suspension``:
        ``E = E_total + v_s . P + m_total |v_s|^2 / 2 + m_total g z_s`` (``P``: :meth:`momentum`).

        Examples
        --------
        >>> tw = PlantTwin(backend="python")
        >>> z = [0.0] * 7
        >>> round(tw.inertial_energy(z, z, (1.0, 0.0, 0.0)) - tw.energy(z, z), 12) == round(tw.m_total / 2, 12)
        True
        """
        v = np.asarray(v_suspension, dtype=float)
        m = self.m_total
        return float(
            self.energy(q, qd) + v @ self.momentum(q, qd) + 0.5 * m * (v @ v) + m * self.g * float(z_suspension)
        )

    def linearize(self, q0=None, eps: float = 1e-6):
        """Linearize the unforced dynamics at rest at ``q0``: x = [q, qd], dx = A x + B u.

        Uses central differences of the exact forward dynamics.  Returns (A, B) with B
        for u = [F_x, F_y, tau_z].
        """
        q0 = np.zeros(N_Q) if q0 is None else np.asarray(q0, float)
        z = np.zeros(N_Q)
        A = np.zeros((2 * N_Q, 2 * N_Q))
        A[:N_Q, N_Q:] = np.eye(N_Q)
        for j in range(N_Q):
            dq = np.zeros(N_Q)
            dq[j] = eps
            A[N_Q:, j] = (self.forward_dynamics(q0 + dq, z) - self.forward_dynamics(q0 - dq, z)) / (2 * eps)
            A[N_Q:, N_Q + j] = (self.forward_dynamics(q0, dq) - self.forward_dynamics(q0, -dq)) / (2 * eps)
        M, _, J, _, _ = self.dynamics_terms(q0, z)
        B = np.zeros((2 * N_Q, 3))
        B[N_Q:] = np.linalg.solve(M, J.T)
        return A, B

    def stiffness(self, q0=None, eps: float = 1e-6) -> np.ndarray:
        """K = dg/dq at ``q0`` by central differences of the gravity vector."""
        q0 = np.zeros(N_Q) if q0 is None else np.asarray(q0, float)
        K = np.zeros((N_Q, N_Q))
        for j in range(N_Q):
            dq = np.zeros(N_Q)
            dq[j] = eps
            K[:, j] = (self.gravity(q0 + dq) - self.gravity(q0 - dq)) / (2 * eps)
        return K


def mode_frequencies(M: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Undamped natural frequencies (rad/s) of M x'' + K x = 0, ascending."""
    lam = np.linalg.eigvals(np.linalg.solve(M, K))
    return np.sort(np.sqrt(np.abs(lam.real)))
