"""Pinocchio reference model of the 7-DoF crane-suspended platform with slung load (test oracle)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp

__all__ = ["DEFAULT_PARAMS", "NQ", "PinocchioPlant"]

#: Number of generalized coordinates (q1..q7).
NQ = 7

#: Default physical parameters (Das et al., IEEE T-ASE 2025, Sec. V.A), SI units.
DEFAULT_PARAMS: dict[str, Any] = {
    "L1": 0.75,
    "L2": 0.75,
    "L3": 0.75,
    "m_cable1": 0.15,
    "m_cable2": 0.32,
    "m_cable3": 0.1,
    "m_hook": 0.0,
    "m_platform": 4.06,
    "I_platform": (0.0646, 0.0646, 0.0682),
    "m_load": 1.4,
    "g": 9.81,
    "d_joint": (0.0,) * NQ,
}

_ZERO3 = (0.0, 0.0, 0.0)
_UPPER = np.triu_indices(NQ, 1)
_LOWER = (_UPPER[1], _UPPER[0])

Input = Any  # a constant array_like, or a callable ``f(t) -> array_like``


def _rod_inertia(mass: float, length: float) -> pin.Inertia:
    """Spatial inertia of a uniform slender rod hanging along -z from its joint.

    Parameters
    ----------
    mass : float
        Rod mass [kg].
    length : float
        Rod length [m].

    Returns
    -------
    pinocchio.Inertia
        Inertia expressed in the joint frame: centre of mass at ``(0, 0, -length/2)``,
        rotational inertia about the COM ``diag(m L^2/12, m L^2/12, 0)``.
    """
    i_t = mass * length**2 / 12.0
    return pin.Inertia(mass, np.array([0.0, 0.0, -length / 2.0]), np.diag([i_t, i_t, 0.0]))


def _point_inertia(mass: float, z: float, rot_inertia: np.ndarray | None = None) -> pin.Inertia:
    """Spatial inertia of a body with COM at ``(0, 0, z)`` of the joint frame.

    Parameters
    ----------
    mass : float
        Mass [kg].
    z : float
        COM position along the joint-frame z axis [m].
    rot_inertia : numpy.ndarray, optional
        3x3 rotational inertia about the COM in joint-frame axes (zero: point mass).

    Returns
    -------
    pinocchio.Inertia
        The spatial inertia.
    """
    inertia = np.zeros((3, 3)) if rot_inertia is None else np.asarray(rot_inertia, dtype=float)
    return pin.Inertia(mass, np.array([0.0, 0.0, z]), inertia)


def _vec(value: Input, t: float, n: int = 3) -> np.ndarray:
    """Evaluate a constant-or-callable input at time ``t`` as a float array of length ``n``."""
    out = np.asarray(value(t) if callable(value) else value, dtype=float).reshape(-1)
    if out.shape != (n,):
        raise ValueError(f"expected {n} values, got shape {out.shape}")
    return out


class PinocchioPlant:
    """Pinocchio model of the suspended platform: a triple spherical pendulum with 7 DoF.

    Kinematic chain (world z up, suspension point at the origin, every link hangs
    along -z of its own frame):

    * joint 1 at the origin, ``R1 = Rx(q1) Ry(q2) Rz(q3)`` (revolute RX, RY, RZ in series);
      link 1: rod ``L1, m_cable1`` plus the hook point mass ``m_hook`` at its end;
    * joint 2 at ``(0, 0, -L1)`` of link 1, ``R2 = R1 Rx(q4) Ry(q5)``; link 2: rod
      ``L2, m_cable2`` rigidly carrying the platform (mass ``m_platform``, principal
      inertia ``I_platform`` in R2 axes) whose COM is at ``(0, 0, -L2)``;
    * joint 3 at the platform COM, ``R3 = R2 Rx(q6) Ry(q7)``; link 3: rod ``L3, m_cable3``
      plus the point load ``m_load`` at ``(0, 0, -L3)``.

    Parameters
    ----------
    params : dict, optional
        Any subset of :data:`DEFAULT_PARAMS` keys: ``L1 L2 L3 m_cable1 m_cable2
        m_cable3 m_hook m_platform I_platform m_load g d_joint``. Unknown keys raise
        ``KeyError``.

    Attributes
    ----------
    params : dict
        The complete parameter set in use.
    model : pinocchio.Model
        The kinematic/dynamic model (joint order q1..q7).
    data : pinocchio.Data
        Workspace for ``model`` (this class is not thread-safe).
    platform_frame, load_frame : int
        Frame ids of the platform COM (on the joint-5 body, R2 axes) and of the load point.
    """

    def __init__(self, params: Mapping[str, Any] | None = None) -> None:
        p = dict(DEFAULT_PARAMS)
        for key, value in (params or {}).items():
            if key not in DEFAULT_PARAMS:
                raise KeyError(f"unknown parameter {key!r}")
            p[key] = value
        p["I_platform"] = tuple(float(v) for v in p["I_platform"])
        p["d_joint"] = tuple(float(v) for v in p["d_joint"])
        if len(p["I_platform"]) != 3 or len(p["d_joint"]) != NQ:
            raise ValueError("I_platform needs 3 values and d_joint needs 7")
        for key in ("L1", "L2", "L3", "m_cable1", "m_cable2", "m_cable3", "m_hook", "m_platform", "m_load", "g"):
            p[key] = float(p[key])
        self.params = p
        self._damping = np.array(p["d_joint"])
        self._g_vec = np.array([0.0, 0.0, -p["g"]])
        self.model = self._build_model(p)
        self.data = self.model.createData()
        self.platform_frame = self.model.getFrameId("platform")
        self.load_frame = self.model.getFrameId("load")

    # ------------------------------------------------------------------ build
    @staticmethod
    def _build_model(p: Mapping[str, Any]) -> pin.Model:
        """Assemble the pinocchio model from a complete parameter dict.

        Parameters
        ----------
        p : Mapping
            Complete parameter set (see :data:`DEFAULT_PARAMS`).

        Returns
        -------
        pinocchio.Model
            Model with joints ``q1..q7`` and frames ``platform`` and ``load``.
        """
        model = pin.Model()
        model.name = "slungload_reference"
        eye = pin.SE3.Identity()

        def down(length: float) -> pin.SE3:
            return pin.SE3(np.eye(3), np.array([0.0, 0.0, -length]))

        # Spherical joint 1: RX -> RY -> RZ at the suspension point.
        j1 = model.addJoint(0, pin.JointModelRX(), eye, "q1")
        j2 = model.addJoint(j1, pin.JointModelRY(), eye, "q2")
        j3 = model.addJoint(j2, pin.JointModelRZ(), eye, "q3")
        model.appendBodyToJoint(j1, pin.Inertia.Zero(), eye)
        model.appendBodyToJoint(j2, pin.Inertia.Zero(), eye)
        link1 = _rod_inertia(p["m_cable1"], p["L1"]) + _point_inertia(p["m_hook"], -p["L1"])
        model.appendBodyToJoint(j3, link1, eye)

        # Joint 2 (RX -> RY) at the end of link 1; link 2 carries the platform.
        j4 = model.addJoint(j3, pin.JointModelRX(), down(p["L1"]), "q4")
        j5 = model.addJoint(j4, pin.JointModelRY(), eye, "q5")
        model.appendBodyToJoint(j4, pin.Inertia.Zero(), eye)
        link2 = _rod_inertia(p["m_cable2"], p["L2"]) + _point_inertia(
            p["m_platform"], -p["L2"], np.diag(p["I_platform"])
        )
        model.appendBodyToJoint(j5, link2, eye)

        # Joint 3 (RX -> RY) at the platform COM; link 3 carries the point load.
        j6 = model.addJoint(j5, pin.JointModelRX(), down(p["L2"]), "q6")
        j7 = model.addJoint(j6, pin.JointModelRY(), eye, "q7")
        model.appendBodyToJoint(j6, pin.Inertia.Zero(), eye)
        link3 = _rod_inertia(p["m_cable3"], p["L3"]) + _point_inertia(p["m_load"], -p["L3"])
        model.appendBodyToJoint(j7, link3, eye)

        for name, joint, length in (("platform", j5, p["L2"]), ("load", j7, p["L3"])):
            model.addFrame(pin.Frame(name, joint, down(length), pin.FrameType.OP_FRAME), False)
        model.gravity.linear = np.array([0.0, 0.0, -p["g"]])
        return model

    # ---------------------------------------------------------------- helpers
    @staticmethod
    def _q(q: Any) -> np.ndarray:
        """Coerce a configuration/velocity to a float array of shape (7,)."""
        out = np.asarray(q, dtype=float).reshape(-1)
        if out.shape != (NQ,):
            raise ValueError(f"expected 7 joint values, got shape {out.shape}")
        return out

    def _set_gravity(self, a_suspension: Any = _ZERO3) -> None:
        """Set the model gravity to ``g_eff = (0, 0, -g) - a_suspension`` (world axes)."""
        self.model.gravity.linear = self._g_vec - _vec(a_suspension, 0.0)

    def _frames(self, q: np.ndarray) -> None:
        """Run forward kinematics, joint Jacobians and frame placements at ``q``."""
        pin.computeJointJacobians(self.model, self.data, q)  # also runs forwardKinematics
        pin.updateFramePlacements(self.model, self.data)

    # -------------------------------------------------------------- dynamics
    def mass_matrix(self, q: Any) -> np.ndarray:
        """Joint-space inertia matrix.

        Parameters
        ----------
        q : array_like, shape (7,)
            Joint configuration ``q1..q7`` [rad].

        Returns
        -------
        numpy.ndarray, shape (7, 7)
            Symmetric ``M(q)`` (from CRBA, upper triangle mirrored).
        """
        m = pin.crba(self.model, self.data, self._q(q)).copy()
        m[_LOWER] = m[_UPPER]  # CRBA fills the upper triangle only
        return m

    def bias(self, q: Any, qd: Any, a_suspension: Any = _ZERO3) -> np.ndarray:
        """Coriolis/centrifugal plus gravity generalized forces, ``C(q, qd) qd + g(q)``.

        Parameters
        ----------
        q, qd : array_like, shape (7,)
            Joint configuration [rad] and velocity [rad/s].
        a_suspension : array_like, shape (3,), optional
            Suspension-point acceleration in world axes [m/s^2]; gravity is replaced by
            ``g_eff = (0, 0, -g) - a_suspension``.

        Returns
        -------
        numpy.ndarray, shape (7,)
            RNEA with zero joint acceleration; joint damping is not included.
        """
        self._set_gravity(a_suspension)
        try:
            return pin.rnea(self.model, self.data, self._q(q), self._q(qd), np.zeros(NQ)).copy()
        finally:
            self.model.gravity.linear = self._g_vec

    def jacobian(self, q: Any) -> np.ndarray:
        """Actuation Jacobian of the platform in its body frame.

        Parameters
        ----------
        q : array_like, shape (7,)
            Joint configuration [rad].

        Returns
        -------
        numpy.ndarray, shape (3, 7)
            Rows ``v_x, v_y`` (platform-COM linear velocity) and ``omega_z`` (angular
            velocity), all in platform (R2) axes: pinocchio ``LOCAL`` frame Jacobian of the
            ``platform`` frame, rows 0, 1 and 5. ``tau = J.T @ [F_x, F_y, tau_z]``.
        """
        self._frames(self._q(q))
        jac = pin.getFrameJacobian(self.model, self.data, self.platform_frame, pin.ReferenceFrame.LOCAL)
        return jac[[0, 1, 5], :].copy()

    def point_jacobians(self, q: Any) -> tuple[np.ndarray, np.ndarray]:
        """World-axes translational Jacobians of the platform COM and of the load point.

        Parameters
        ----------
        q : array_like, shape (7,)
            Joint configuration [rad].

        Returns
        -------
        Jp, Jl : numpy.ndarray, shape (3, 7)
            ``d(p_platform)/dt = Jp @ qd`` and ``d(p_load)/dt = Jl @ qd`` (world axes).
        """
        self._frames(self._q(q))
        out = []
        for fid in (self.platform_frame, self.load_frame):
            jac = pin.getFrameJacobian(self.model, self.data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            out.append(jac[:3, :].copy())
        return out[0], out[1]

    def generalized_force(
        self, q: Any, qd: Any, u: Any = _ZERO3, F_wind_platform: Any = _ZERO3, F_wind_load: Any = _ZERO3
    ) -> np.ndarray:
        """Applied generalized force: actuation, wind and joint damping.

        Parameters
        ----------
        q, qd : array_like, shape (7,)
            Joint configuration [rad] and velocity [rad/s].
        u : array_like, shape (3,), optional
            Platform wrench ``[F_x, F_y, tau_z]`` in platform body axes [N, N, N m].
        F_wind_platform, F_wind_load : array_like, shape (3,), optional
            External forces in world axes at the platform COM and at the load point [N].

        Returns
        -------
        numpy.ndarray, shape (7,)
            ``J^T u + Jp^T F_wind_platform + Jl^T F_wind_load - d_joint * qd``.
        """
        q = self._q(q)
        jp, jl = self.point_jacobians(q)
        jb = pin.getFrameJacobian(self.model, self.data, self.platform_frame, pin.ReferenceFrame.LOCAL)[[0, 1, 5], :]
        return (
            jb.T @ _vec(u, 0.0)
            + jp.T @ _vec(F_wind_platform, 0.0)
            + jl.T @ _vec(F_wind_load, 0.0)
            - self._damping * self._q(qd)
        )

    def forward_dynamics(
        self,
        q: Any,
        qd: Any,
        u: Any = _ZERO3,
        F_wind_platform: Any = _ZERO3,
        F_wind_load: Any = _ZERO3,
        a_suspension: Any = _ZERO3,
    ) -> np.ndarray:
        """Joint accelerations from the articulated-body algorithm.

        Parameters
        ----------
        q, qd : array_like, shape (7,)
            Joint configuration [rad] and velocity [rad/s].
        u : array_like, shape (3,), optional
            Platform wrench ``[F_x, F_y, tau_z]`` in platform body axes.
        F_wind_platform, F_wind_load : array_like, shape (3,), optional
            World-axes forces at the platform COM and at the load point [N].
        a_suspension : array_like, shape (3,), optional
            Suspension-point acceleration in world axes [m/s^2] (base excitation).

        Returns
        -------
        numpy.ndarray, shape (7,)
            ``qdd`` solving ``M qdd + C qd + g_eff = tau`` with damping included in ``tau``.
        """
        q, qd = self._q(q), self._q(qd)
        tau = self.generalized_force(q, qd, u, F_wind_platform, F_wind_load)
        self._set_gravity(a_suspension)
        try:
            return pin.aba(self.model, self.data, q, qd, tau).copy()
        finally:
            self.model.gravity.linear = self._g_vec

    def external_forces(
        self, q: Any, u: Any = _ZERO3, F_wind_platform: Any = _ZERO3, F_wind_load: Any = _ZERO3
    ) -> list[pin.Force]:
        """The wrench and the wind as Pinocchio's external forces, one per joint (joint-local axes).

        Parameters
        ----------
        q : array_like, shape (7,)
            Joint configuration [rad].
        u : array_like, shape (3,), optional
            Platform wrench ``[F_x, F_y, tau_z]`` in platform body axes, at the platform COM.
        F_wind_platform, F_wind_load : array_like, shape (3,), optional
            World-axes forces at the platform COM and at the load point [N].

        Returns
        -------
        list of pinocchio.Force
            ``model.njoints`` spatial forces about each joint's origin in its axes: on joint 5 (R2
            axes, origin at the hook) the thrust, ``tau_z`` and the platform's wind at
            ``(0, 0, -L2)``; on joint 7 (R3 axes, origin at the platform COM) the load's wind at
            ``(0, 0, -L3)``.
        """
        q = self._q(q)
        pin.forwardKinematics(self.model, self.data, q)
        u = _vec(u, 0.0)
        fext = [pin.Force.Zero() for _ in range(self.model.njoints)]
        for joint, length, force, torque in (
            (5, self.params["L2"], np.array([u[0], u[1], 0.0]), np.array([0.0, 0.0, u[2]])),
            (7, self.params["L3"], np.zeros(3), np.zeros(3)),
        ):
            wind = _vec(F_wind_platform if joint == 5 else F_wind_load, 0.0)
            f_local = force + self.data.oMi[joint].rotation.T @ wind
            at = np.array([0.0, 0.0, -length])
            fext[joint] = pin.Force(f_local, np.cross(at, f_local) + torque)
        return fext

    def suspension_force(
        self,
        q: Any,
        qd: Any,
        u: Any = _ZERO3,
        F_wind_platform: Any = _ZERO3,
        F_wind_load: Any = _ZERO3,
        a_suspension: Any = _ZERO3,
    ) -> np.ndarray:
        """Force the cable exerts on the suspension point, world axes: RNEA's reaction at joint 1.

        ``qdd`` comes from the articulated-body algorithm (:meth:`forward_dynamics`); the
        recursive Newton-Euler algorithm at ``(q, qd, qdd)`` with gravity ``g_eff`` and the
        external forces of :meth:`external_forces` then gives the spatial force ``f_1`` the
        support transmits to the chain through joint 1 (in joint 1's axes); the force on the
        support is ``-R(q1) f_1.linear``.

        Parameters
        ----------
        q, qd : array_like, shape (7,)
            Joint configuration [rad] and velocity [rad/s].
        u, F_wind_platform, F_wind_load, a_suspension : array_like, shape (3,), optional
            Inputs as in :meth:`forward_dynamics`.

        Returns
        -------
        numpy.ndarray, shape (3,)
            The force [N]; ``(0, 0, -m_total g)`` at rest.
        """
        q, qd = self._q(q), self._q(qd)
        qdd = self.forward_dynamics(q, qd, u, F_wind_platform, F_wind_load, a_suspension)
        fext = self.external_forces(q, u, F_wind_platform, F_wind_load)
        self._set_gravity(a_suspension)
        try:
            pin.rnea(self.model, self.data, q, qd, qdd, fext)
        finally:
            self.model.gravity.linear = self._g_vec
        return -(self.data.oMi[1].rotation @ self.data.f[1].linear)

    # ------------------------------------------------------------ kinematics
    def platform_position(self, q: Any) -> np.ndarray:
        """Platform COM position in world axes relative to the suspension point [m]."""
        pin.framesForwardKinematics(self.model, self.data, self._q(q))
        return self.data.oMf[self.platform_frame].translation.copy()

    def platform_rotation(self, q: Any) -> np.ndarray:
        """Platform attitude ``R2 = Rx(q1) Ry(q2) Rz(q3) Rx(q4) Ry(q5)`` (body to world)."""
        pin.framesForwardKinematics(self.model, self.data, self._q(q))
        return self.data.oMf[self.platform_frame].rotation.copy()

    def load_position(self, q: Any) -> np.ndarray:
        """Load point position in world axes relative to the suspension point [m]."""
        pin.framesForwardKinematics(self.model, self.data, self._q(q))
        return self.data.oMf[self.load_frame].translation.copy()

    def energy(self, q: Any, qd: Any) -> float:
        """Total mechanical energy (kinetic + gravitational potential) [J].

        Parameters
        ----------
        q, qd : array_like, shape (7,)
            Joint configuration [rad] and velocity [rad/s].

        Returns
        -------
        float
            ``0.5 qd^T M qd + sum_i m_i g z_i`` with ``z_i`` the height of each COM
            relative to the suspension point (standard gravity; ``a_suspension`` ignored).
        """
        q, qd = self._q(q), self._q(qd)
        kinetic = pin.computeKineticEnergy(self.model, self.data, q, qd)
        potential = pin.computePotentialEnergy(self.model, self.data, q)
        return float(kinetic + potential)

    # ------------------------------------------------------------ simulation
    def simulate(
        self,
        q0: Any,
        qd0: Any,
        t_end: float,
        dt: float,
        u: Input = _ZERO3,
        F_wind_platform: Input = _ZERO3,
        F_wind_load: Input = _ZERO3,
        a_suspension: Input = _ZERO3,
        rtol: float = 1e-12,
        atol: float = 1e-12,
        max_rhs_evals: int = 200_000,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Integrate the dynamics with an adaptive high-order integrator (DOP853).

        Parameters
        ----------
        q0, qd0 : array_like, shape (7,)
            Initial configuration [rad] and velocity [rad/s].
        t_end : float
            Final time [s].
        dt : float
            Output sampling interval [s]; samples at ``0, dt, 2 dt, ...`` up to ``t_end``.
        u, F_wind_platform, F_wind_load, a_suspension : array_like or callable, optional
            Inputs as in :meth:`forward_dynamics`; each is a constant (3,) array or a
            callable ``f(t) -> (3,)``.
        rtol, atol : float, optional
            Integrator tolerances (default 1e-12).
        max_rhs_evals : int, optional
            Abort after this many right-hand-side evaluations (guards against a stiff or
            singular model stalling a test run; 5 s of the default plant needs ~7000).

        Returns
        -------
        t : numpy.ndarray, shape (n,)
            Sample times.
        q, qd : numpy.ndarray, shape (n, 7)
            Sampled configuration and velocity.

        Raises
        ------
        RuntimeError
            If the integrator fails or exceeds ``max_rhs_evals``.
        """
        n = int(np.floor(t_end / dt + 1e-9)) + 1
        t_eval = np.arange(n) * dt

        evals = 0

        def rhs(t: float, x: np.ndarray) -> np.ndarray:
            nonlocal evals
            evals += 1
            if evals > max_rhs_evals:
                raise RuntimeError(f"more than {max_rhs_evals} RHS evaluations before t_end")
            qdd = self.forward_dynamics(
                x[:NQ], x[NQ:], _vec(u, t), _vec(F_wind_platform, t), _vec(F_wind_load, t), _vec(a_suspension, t)
            )
            return np.concatenate((x[NQ:], qdd))

        x0 = np.concatenate((self._q(q0), self._q(qd0)))
        sol = solve_ivp(rhs, (0.0, float(t_eval[-1])), x0, method="DOP853", t_eval=t_eval, rtol=rtol, atol=atol)
        if not sol.success:
            raise RuntimeError(f"DOP853 failed: {sol.message}")
        return sol.t, sol.y[:NQ].T.copy(), sol.y[NQ:].T.copy()
