"""The passive-force callback that makes MuJoCo integrate the Lamb Lagrangian.

Scheme (docs/design.md has the longer argument)
-----------------------------------------------
The fluid adds inertia: the true equations are (M + A_q) q'' = f + G_q, where M is MuJoCo's mass
matrix (shells, isolated added masses, internal masses), f every other smooth force and
-A_q q'' + G_q the fluid force (:mod:`hydro_plugin.forces`). MuJoCo asks the passive callback for
a force before it knows q''. MuJoCo will then compute q'' = M_eff^-1 (f + tau), with
M_eff = M for RK4 and M + h diag(damping) for Euler (its implicit joint damping). So the callback
solves the coupled system itself at the current state,

    q''* = (M_eff + A_q)^-1 (f + G_q),

and returns tau = G_q - A_q q''*. MuJoCo's own solve then reproduces q''* exactly: each force
evaluation is the exact acceleration of the Lagrangian, not a lagged one, so the integrator keeps
its order (Euler first, RK4 fourth) and momentum is conserved to integration accuracy. The cost is
one extra evaluation of f (actuation and bias forces) and a dense nv x nv solve per call.

Constraint forces (contact, joint limits) are solved by MuJoCo afterwards with M only: in
contact, and while a compliant mass sits on its joint limit, the constraint response ignores the
fluid's configuration-dependent inertia (it is exact otherwise).

Supported integrators: Euler and RK4. Implicit and implicitfast fold velocity derivatives of
forces into the solve (M - h D), which this scheme would have to replicate; installing on such a
model raises.

Installation is per model. MuJoCo has one process-wide passive callback; this module installs a
dispatcher that looks the model up by address, calls whatever callback was set before it (for
every model), and adds the fluid forces for installed models only. Removing the last installed
model restores the previous callback.
"""

from __future__ import annotations

import sys
import warnings
import weakref
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import mujoco
import numpy as np

from hydro_plugin.fluid_model import FluidModel, check_separation, read_fluid_model, sphere_centres
from hydro_plugin.forces import generalized_terms

SUPPORTED_INTEGRATORS = {
    int(mujoco.mjtIntegrator.mjINT_EULER): "Euler",
    int(mujoco.mjtIntegrator.mjINT_RK4): "RK4",
}

PassiveCallback = Callable[[mujoco.MjModel, mujoco.MjData], None]


class PluginHandle:
    """What both implementations' handles share: the model, its fluid, context management."""

    implementation = ""

    def __init__(self, model: mujoco.MjModel, fluid: FluidModel) -> None:
        self.fluid = fluid
        self._address = model._address
        self._model = weakref.ref(model)

    @property
    def model(self) -> mujoco.MjModel | None:
        return self._model()

    @property
    def active(self) -> bool:  # pragma: no cover - overridden
        raise NotImplementedError

    def uninstall(self) -> None:  # pragma: no cover - overridden
        raise NotImplementedError

    def __enter__(self) -> PluginHandle:
        return self

    def __exit__(self, *exc: object) -> None:
        self.uninstall()

    def __repr__(self) -> str:
        names = ", ".join(s.name for s in self.fluid.spheres)
        state = "active" if self.active else "removed"
        return (
            f"{type(self).__name__}({names}; rho={self.fluid.rho:g}, "
            f"variant={self.fluid.variant}, {state})"
        )


class FluidPlugin(PluginHandle):
    """The fluid forces installed on one model. Use :func:`install` to make one."""

    implementation = "python"

    def __init__(self, model: mujoco.MjModel, fluid: FluidModel) -> None:
        super().__init__(model, fluid)
        self.ncalls = 0

    @property
    def active(self) -> bool:
        return _REGISTRY.get(self._address) is self

    def uninstall(self) -> None:
        """Remove the fluid forces from this model (idempotent)."""
        if _REGISTRY.get(self._address) is self:
            del _REGISTRY[self._address]
            _release_dispatcher()

    # ---------------------------------------------------------------- the force evaluation
    def apply(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        """Add the fluid's generalized force to d.qfrc_passive (see the module docstring)."""
        self.ncalls += 1
        integrator = int(m.opt.integrator)
        if integrator not in SUPPORTED_INTEGRATORS:
            raise RuntimeError(_integrator_message(integrator))
        _check_finite(m, d)
        A_q, G_q = generalized_terms(self.fluid, sphere_centres(self.fluid, d), d.qvel)

        # Every other smooth force, as MuJoCo is about to sum it. The control callback, actuation
        # and bias forces come after the passive stage, so evaluate them here (they are pure
        # functions of the state, the time and the controls; MuJoCo recomputes the same values).
        control = mujoco.get_mjcb_control()
        if control is not None:
            control(m, d)
        _check_finite_controls(m, d)
        mujoco.mj_fwdActuation(m, d)
        # scratch is allocated per call: threads stepping this model must not share it
        bias = np.empty(m.nv)
        mujoco.mj_rne(m, d, 0, bias)
        f = d.qfrc_passive + d.qfrc_actuator + d.qfrc_applied - bias
        if d.xfrc_applied.any():
            f = f + self._external(m, d)

        inertia = np.empty((m.nv, m.nv))
        mujoco.mj_fullM(m, d, inertia)
        inertia += A_q
        if integrator == mujoco.mjtIntegrator.mjINT_EULER and not (
            m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_EULERDAMP
        ):
            # MuJoCo's Euler integrates joint damping implicitly: it solves with M + h B.
            inertia.flat[:: m.nv + 1] += m.opt.timestep * m.dof_damping
        qacc = np.linalg.solve(inertia, f + G_q)
        tau = G_q - A_q @ qacc
        if not np.all(np.isfinite(tau)):
            raise FloatingPointError(f"fluid force became non-finite at t = {d.time:.6g}: {tau}")
        d.qfrc_passive += tau

    def _external(self, m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
        qfrc = np.zeros(m.nv)
        for body in np.flatnonzero(np.any(d.xfrc_applied != 0, axis=1)):
            mujoco.mj_applyFT(
                m,
                d,
                d.xfrc_applied[body, :3],
                d.xfrc_applied[body, 3:],
                d.xipos[body],
                int(body),
                qfrc,
            )
        return qfrc


def _integrator_message(integrator: int) -> str:
    name = mujoco.mjtIntegrator(integrator).name
    supported = ", ".join(SUPPORTED_INTEGRATORS.values())
    return (
        f"the fluid plugin supports the {supported} integrators, not {name}: implicit "
        f"integrators fold force derivatives into their solve, which the exact added-mass scheme "
        f'does not replicate; set <option integrator="Euler"/> or "RK4"'
    )


def _check_finite(m: mujoco.MjModel, d: mujoco.MjData) -> None:
    if np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all():
        return
    for field, values, to_joint in (
        ("qpos", d.qpos, m.jnt_qposadr),
        ("qvel", d.qvel, m.jnt_dofadr),
    ):
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            joint = int(np.searchsorted(to_joint, bad[0], side="right") - 1)
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, joint) or f"#{joint}"
            raise FloatingPointError(
                f"non-finite {field} of joint '{name}' at t = {d.time:.6g}: {values[bad[0]]}"
            )


def _check_finite_controls(m: mujoco.MjModel, d: mujoco.MjData) -> None:
    # mujoco 4.0.1's mj_fwdActuation does not return on a NaN control: catch it first.
    if m.nu and not np.isfinite(d.ctrl).all():
        a = int(np.flatnonzero(~np.isfinite(d.ctrl))[0])
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a) or f"#{a}"
        raise FloatingPointError(f"non-finite ctrl of actuator '{name}' at t = {d.time:.6g}")


# ------------------------------------------------------------------- registry and dispatch

_REGISTRY: dict[int, FluidPlugin] = {}
_previous: PassiveCallback | None = None
_dispatching = False


def _dispatch(m: mujoco.MjModel, d: mujoco.MjData) -> None:
    if _previous is not None:
        _previous(m, d)
    plugin = _REGISTRY.get(m._address)
    if plugin is not None:
        plugin.apply(m, d)


def _acquire_dispatcher() -> None:
    global _previous, _dispatching
    if not _dispatching:
        current = mujoco.get_mjcb_passive()
        _previous = current if current is not _dispatch else None
        mujoco.set_mjcb_passive(_dispatch)
        _dispatching = True


def _release_dispatcher() -> None:
    global _previous, _dispatching
    if _dispatching and not _REGISTRY:
        if mujoco.get_mjcb_passive() is _dispatch:
            mujoco.set_mjcb_passive(_previous)
        _previous = None
        _dispatching = False


def _forget(address: int, plugin: FluidPlugin) -> None:
    if _REGISTRY.get(address) is plugin:
        del _REGISTRY[address]
        _release_dispatcher()


def check_model(model: mujoco.MjModel) -> FluidModel:
    """Validate `model` for the fluid plugin and return its fluid parameters (raises ValueError)."""
    if int(model.opt.integrator) not in SUPPORTED_INTEGRATORS:
        raise ValueError(_integrator_message(model.opt.integrator))
    fluid = read_fluid_model(model)
    unsupported = {
        "dof_dampingpoly (polynomial joint damping)": getattr(model, "dof_dampingpoly", None),
        "tendon_damping": model.tendon_damping if model.ntendon else None,
        "actuator_damping": getattr(model, "actuator_damping", None),
    }
    for field, values in unsupported.items():
        if values is not None and np.any(np.asarray(values) != 0):
            raise ValueError(
                f"model sets {field}; the fluid plugin reproduces MuJoCo's implicit damping only "
                f"for linear joint damping (dof_damping)"
            )
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    check_separation(fluid, sphere_centres(fluid, data))
    return fluid


def install(model: mujoco.MjModel, implementation: str = "auto") -> FluidPlugin:
    """Add the ideal-fluid forces to every simulation of `model`; returns the plugin handle.

    Raises ValueError naming the body or field when the model's fluid declaration is missing or
    wrong, or when the integrator is not supported. Installing twice replaces the first.

    `implementation`: ``"python"`` is this module's dispatcher (the readable specification);
    ``"compiled"`` the numba callback of :mod:`hydro_plugin.compiled` (same physics and scheme, no
    GIL; needs numba, the ``fast`` extra; returns a ``CompiledFluidPlugin``); ``"auto"`` (default)
    picks compiled when numba imports and nothing stands in its way, else python (see
    :func:`_choose_implementation`). One
    implementation serves a process at a time: asking for the other one while a different model
    uses the first raises RuntimeError.
    """
    fluid = check_model(model)
    if _choose_implementation(model, implementation) == "compiled":
        from hydro_plugin import compiled

        uninstall_python = _REGISTRY.get(model._address)
        if uninstall_python is not None:
            uninstall_python.uninstall()
        return compiled.install(model, fluid)
    compiled_module = _compiled_module()
    if compiled_module is not None:
        compiled_module.uninstall(model)
    plugin = FluidPlugin(model, fluid)
    _acquire_dispatcher()
    _REGISTRY[model._address] = plugin
    weakref.finalize(model, _forget, model._address, plugin)
    return plugin


def uninstall(model: mujoco.MjModel) -> None:
    """Remove the fluid forces from `model` (no-op if none are installed)."""
    plugin = _REGISTRY.get(model._address)
    if plugin is not None:
        plugin.uninstall()
    compiled_module = _compiled_module()
    if compiled_module is not None:
        compiled_module.uninstall(model)


def plugin_for(model: mujoco.MjModel) -> FluidPlugin | None:
    """The plugin installed on `model` (either implementation), or None."""
    plugin = _REGISTRY.get(model._address)
    compiled_module = _compiled_module()
    if plugin is None and compiled_module is not None:
        return compiled_module.plugin_for(model)
    return plugin


@contextmanager
def suspended() -> Iterator[None]:
    """Clear MuJoCo's passive and control callbacks inside the block, restore them after.

    With mujoco 4.0.1, compiling any model (``MjModel.from_xml_*``, ``MjSpec.compile``,
    ``dm_control.mujoco.Physics.from_*``) while a *Python* callback is set fails with "engine
    error: Python exception raised": compilation runs the pipeline on an mjModel that has no Python
    wrapper yet, and the bindings cannot hand it to the callback. ``mjcf.load`` and
    ``mjcf.builder.build_model`` compile inside this guard; wrap other compile calls in it while a
    plugin is installed.
    """
    passive, control = mujoco.get_mjcb_passive(), mujoco.get_mjcb_control()
    mujoco.set_mjcb_passive(None)
    mujoco.set_mjcb_control(None)
    try:
        yield
    finally:
        mujoco.set_mjcb_passive(passive)
        mujoco.set_mjcb_control(control)


@contextmanager
def installed(model: mujoco.MjModel, implementation: str = "auto") -> Iterator[FluidPlugin]:
    """Context manager: the fluid forces are active on `model` inside the block."""
    plugin = install(model, implementation)
    try:
        yield plugin
    finally:
        plugin.uninstall()


# ------------------------------------------------------- choosing the implementation (compiled)

IMPLEMENTATIONS = ("python", "compiled", "auto")


def _compiled_module():
    """hydro_plugin.compiled if something imported it already (this never imports numba)."""
    return sys.modules.get("hydro_plugin.compiled")


def _choose_implementation(model: mujoco.MjModel, implementation: str) -> str:
    """Pick "python" or "compiled" for installing on `model` (one implementation per process).

    "auto" is compiled unless numba (or the compiled module) does not import, another model uses
    the Python implementation, or a Python passive callback is set (the compiled callback chains
    only to C callbacks).
    """
    if implementation not in IMPLEMENTATIONS:
        raise ValueError(f"implementation must be one of {IMPLEMENTATIONS}, got {implementation!r}")
    compiled_module = _compiled_module()
    python_others = any(address != model._address for address in _REGISTRY)
    compiled_others = compiled_module is not None and any(
        address != model._address for address in compiled_module._PLUGINS
    )
    if implementation == "python":
        if compiled_others:
            raise RuntimeError(
                "the compiled fluid callback serves other models in this process; install this "
                "one with implementation='compiled' too, or uninstall those first"
            )
        return "python"
    if implementation == "auto":
        if python_others:
            return "python"
        if compiled_others:
            return "compiled"
        try:
            from hydro_plugin import compiled
        except ImportError:  # no numba
            return "python"
        except Exception as exc:  # e.g. MuJoCo's structs not where the compiled callback reads
            warnings.warn(f"using the Python fluid callback: {exc}", stacklevel=3)
            return "python"
        return "compiled" if compiled.chainable() else "python"
    if python_others:
        raise RuntimeError(
            "the Python fluid callback serves other models in this process; install this one "
            "with implementation='python' too, or uninstall those first"
        )
    try:
        from hydro_plugin import compiled  # noqa: F401
    except ImportError as exc:
        raise ImportError(
            "implementation='compiled' needs numba: pip install 'coupled-spheres[fast]'"
        ) from exc
    return "compiled"
