"""Spheres on every joint type through the Python API: rollout(), the sweeps, hydro_plugin.state.

Physics specifications (Dear, Kelly, Choset, Secs. II-III; the Lamb Lagrangian
L = T_bodies + 1/2 V.(A_0 + A(P)) V - U superposed over pairs), on mechanisms beyond the paper's
slides: free joints (qpos holds quaternions, nq != nv), a sphere fixed to the world (an
obstacle: it changes the others' inertia and takes momentum through its support), a welded pair
(a rigid dumbbell), a hinge pendulum. Energy is conserved whenever nothing external does work;
linear momentum (bodies plus fluid impulse) only when no external force acts; trajectories agree
with the independent reference comparisons.mechanism (slide and hinge chains; a free sphere
that does not turn the fluid is three slides there). Bad mechanisms are refused naming the body.

Measured with RK4 at h = 1e-4 (printed with -s): energy drifts ~1e-14 over 1-1.5 s; the hinge
pendulum beside a free sphere agrees with the reference to ~1e-11 in the centres over 1.5 s and
the free dumbbell with the planar reference to ~1e-10 (both asserted at 1e-9). Spheres with and
without a ballast (mjcf.schema) on a curved path: MuJoCo's bias force carries the ballast's
J'q' share, the plugin only the rest (a ballast that moved the physics was a bug).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

import hydro_plugin
from comparisons import sweeps
from comparisons.inputs import Sinusoid
from comparisons.mechanism import Mechanism, simulate
from comparisons.mechanism import energy as reference_energy
from comparisons.mechanism import momentum as reference_momentum
from comparisons.mujoco_rollout import initial_state, rollout
from hydro_plugin import state
from mjcf.builder import add_ballast
from mjcf.fluid import declare_fluid, tag_fluid_sphere

_SLIDE, _HINGE = mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_HINGE
_INTEGRATORS = {"rk4": mujoco.mjtIntegrator.mjINT_RK4, "euler": mujoco.mjtIntegrator.mjINT_EULER}
RHO = 1.0


# ------------------------------------------------------------------ mechanisms
def _spec(h: float = 1e-4, integrator: str = "rk4") -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    spec.option.gravity = [0.0, 0.0, 0.0]
    spec.option.timestep = h
    spec.option.integrator = _INTEGRATORS[integrator]
    declare_fluid(spec, RHO, "paper")
    return spec


def _sphere(parent, name: str, pos, R: float, shell: float, *, free=False, ballast=True, offset=0):
    """A fluid sphere body (shell inertia (2/3) m R^2), its geom `offset` along x from the body
    origin; with `ballast`, the builder's point mass at the centre (offset 0 only)."""
    body = parent.add_body(
        name=name, pos=list(pos), mass=shell, ipos=[offset, 0, 0],
        inertia=[2.0 / 3.0 * shell * R**2] * 3, explicitinertial=True,
    )  # fmt: skip
    if free:
        body.add_freejoint(name=f"{name}_free")
    body.add_geom(name=f"{name}_geom", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[R, 0, 0],
                  pos=[offset, 0, 0], condim=1)  # fmt: skip
    tag_fluid_sphere(body)
    if ballast:
        assert offset == 0
        add_ballast(body, RHO, R)
    return body


def _obstacle_model(free_rock: bool) -> mujoco.MjModel:
    """A free sphere ``ball`` beside a sphere ``rock`` fixed to the world (or free)."""
    spec = _spec()
    _sphere(spec.worldbody, "ball", (0, 0, 0), 1.0, 1.5, free=True)
    _sphere(spec.worldbody, "rock", (3.0, 0.8, 0.3), 1.2, 0.7, free=free_rock)
    return spec.compile()


def _dumbbell(ballast: bool, planar: bool = False, drive: bool = False, **kw) -> mujoco.MjSpec:
    """Spheres ``left`` (R 1) and ``right`` (R 0.7) welded to a bar on a free joint (or on
    slides x, y and hinge th: the planar mechanism of the reference). `drive`: an internal
    mass in ``left`` on slide ``xi1`` along the bar, with a position servo ``servo_xi1``."""
    spec = _spec(**kw)
    bar = spec.worldbody.add_body(name="bar", pos=[0.3, -0.2, 0], mass=0.4, ipos=[0.1, 0, 0],
                                  inertia=[0.02, 0.3, 0.3], explicitinertial=True)  # fmt: skip
    if planar:
        for name, kind, axis in (("x", _SLIDE, (1, 0, 0)), ("y", _SLIDE, (0, 1, 0)),
                                 ("th", _HINGE, (0, 0, 1))):  # fmt: skip
            bar.add_joint(name=name, type=kind, axis=list(axis))
    else:
        bar.add_freejoint(name="bar_free")
    left = _sphere(bar, "left", (-1.6, 0, 0), 1.0, 1.0, ballast=ballast)
    _sphere(bar, "right", (1.9, 0, 0), 0.7, 0.5, ballast=ballast)
    if drive:
        mass = left.add_body(name="mass1", mass=2.0, ipos=[0, 0, 0], inertia=[0.01] * 3,
                             explicitinertial=True)  # fmt: skip
        mass.add_joint(name="xi1", type=_SLIDE, axis=[1, 0, 0], range=[-0.5, 0.5])
        act = spec.add_actuator(name="servo_xi1", target="xi1", trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=900.0, kv=60.0)
    return spec


def _pendulum(ball_on: str, bob_ballast: bool) -> mujoco.MjModel:
    """A spring hinge ``swing`` (k = 5, about z at the origin) whose arm carries the sphere
    ``bob`` at 3 (geom off its body's origin when it has no ballast), beside a sphere ``ball``
    on a free joint or on slides bx, by, bz (the reference's form of the same motion)."""
    spec = _spec()
    arm = spec.worldbody.add_body(name="arm", mass=0.5, ipos=[1.5, 0.1, 0],
                                  iquat=[math.cos(0.3), 0, math.sin(0.3), 0],
                                  inertia=[0.05, 0.08, 0.11], explicitinertial=True)  # fmt: skip
    arm.add_joint(name="swing", type=_HINGE, axis=[0, 0, 1], stiffness=5.0)
    if bob_ballast:
        _sphere(arm, "bob", (3.0, 0, 0), 1.0, 1.0)
    else:
        holder = arm.add_body(name="holder", pos=[2.6, 0, 0], mass=1e-3, inertia=[1e-4] * 3,
                              explicitinertial=True)  # fmt: skip
        _sphere(holder, "bob", (0, 0, 0), 1.0, 1.0, ballast=False, offset=0.4)
    start = (4.2, 3.4, 0.0)
    ball = _sphere(spec.worldbody, "ball", start, 1.0, 2.0, free=ball_on == "free")
    if ball_on == "slides":
        for c, axis in enumerate(np.eye(3)):
            ball.add_joint(name="b" + "xyz"[c], type=_SLIDE, axis=list(axis), ref=start[c])
    return spec.compile()


def _drift(values: np.ndarray, scale: float) -> float:
    return float(np.abs(values - values[0]).max() / scale)


# ------------------------------------------------------------------ 1. free spheres, an obstacle
@pytest.mark.parametrize("free_rock", [False, True], ids=["fixed-obstacle", "two-free"])
def test_free_sphere_beside_a_fixed_or_free_sphere(free_rock: bool) -> None:
    """Energy is conserved in both cases; linear momentum only when both spheres are free (a
    fixed sphere's support pushes back on the fluid). Two free spheres also conserve angular
    momentum."""
    model = _obstacle_model(free_rock)
    assert model.nq != model.nv  # quaternions in qpos
    data = mujoco.MjData(model)
    data.qvel[:6] = [0.2, 0.5, 0.05, 0.3, -0.2, 0.5]  # passes by the rock, spinning
    if free_rock:
        data.qvel[6:12] = [-0.1, -0.3, 0.1, 0.1, 0.2, -0.3]
    mujoco.mj_forward(model, data)
    L0 = state.angular_momentum(model, data)
    run = rollout(model, {}, 1.0, data=data, sample_every=500, record_invariants=True)
    assert run.t[-1] == pytest.approx(1.0) and run.contact_time is None
    assert run.qpos.shape[1] == model.nq and run.joint("ball_free").shape == (len(run.t), 7)
    assert run.joint_velocity("ball_free").shape == (len(run.t), 6)
    assert np.linalg.norm(run.centres[-1, 0] - run.centres[0, 0]) > 0.4
    p = run.momentum
    energy, momentum = _drift(run.energy, run.energy[0]), _drift(p, np.linalg.norm(p[0]))
    print(f"free_rock={free_rock}: energy drift {energy:.2e}, momentum change {momentum:.2e}")
    assert energy <= 1e-10
    if free_rock:
        assert momentum <= 1e-10
        # data holds the run's last state
        np.testing.assert_allclose(state.angular_momentum(model, data), L0, atol=1e-10)
    else:
        assert momentum > 1e-3  # the obstacle is an external force


# ------------------------------------------------------------------ 2. a rigid dumbbell
@pytest.mark.parametrize("ballast", [False, True])
def test_a_welded_pair_moves_as_one_rigid_body(ballast: bool) -> None:
    """Given a velocity in the plane, the dumbbell on a free joint stays in the plane, keeps
    its shape, conserves energy, momentum and angular momentum, and follows the reference's
    planar dumbbell (slides x, y, hinge th) to integration accuracy."""
    model = _dumbbell(ballast).compile()
    data = mujoco.MjData(model)
    v = (0.4, 0.25, 0.3)  # vx, vy, omega_z
    data.qvel[[0, 1, 5]] = v
    mujoco.mj_forward(model, data)
    L0 = state.angular_momentum(model, data)
    run = rollout(model, {}, 1.5, data=data, sample_every=500, record_invariants=True)
    L = state.angular_momentum(model, data)
    mech = Mechanism.from_model(_dumbbell(ballast, planar=True).compile())
    reference = simulate(mech, [0.0, 0.0, 0.0], v, run.t)
    errors = {
        "energy": _drift(run.energy, run.energy[0]),
        "momentum": _drift(run.momentum, np.linalg.norm(run.momentum[0])),
        "shape": float(np.ptp(np.linalg.norm(run.centres[:, 1] - run.centres[:, 0], axis=1))),
        "reference": float(np.abs(run.centres - reference.centres).max()),
    }
    print(f"dumbbell, ballast={ballast}: " + ", ".join(f"{k} {e:.2e}" for k, e in errors.items()))
    assert np.ptp(run.joint("bar_free")[:, 6]) > 0.1  # it turns (quaternion z)
    assert np.all(np.abs(run.centres[:, :, 2]) < 1e-14)
    assert errors["energy"] <= 1e-10 and errors["momentum"] <= 1e-10
    assert errors["shape"] <= 1e-12
    assert errors["reference"] <= 1e-9
    np.testing.assert_allclose(L, L0, atol=1e-10 * np.linalg.norm(L0))


def test_a_dumbbell_translating_along_its_axis_feels_no_force() -> None:
    """D'Alembert: a rigid body translating steadily along a symmetry axis in an ideal fluid
    keeps its velocity (no drag, no Munk moment along that axis)."""
    model = _dumbbell(ballast=True).compile()
    data = mujoco.MjData(model)
    data.qvel[0] = 0.5
    mujoco.mj_step(model, data, 10_000)
    np.testing.assert_allclose(data.qvel, [0.5, 0, 0, 0, 0, 0], atol=1e-13)


def test_a_driven_dumbbell_from_the_initial_state_and_a_sweep(tmp_path) -> None:
    """The project's initial state (zero generalized momentum along every dof that moves a
    sphere centre, here the free joint's) gives zero total momentum of bodies and fluid; a rigid
    body then
    cannot swim (its added inertia is constant): the rollout's momentum stays zero and the
    sweep (scenario mjcf, free joint: nq != nv) measures a constant separation, no drift."""
    spec = _dumbbell(ballast=True, drive=True, h=1e-3, integrator="euler")
    model = spec.compile()
    data = mujoco.MjData(model)
    initial_state(model, data, {"xi1": Sinusoid(0.3, 4.0)})
    # the centres lie on the bar's x axis: turning about it moves no fluid (dof 3)
    assert list(state.sphere_dofs(model, data=data)) == [0, 1, 2, 4, 5]
    np.testing.assert_allclose(state.linear_momentum(model, data), 0.0, atol=1e-13)
    run = rollout(model, {"xi1": Sinusoid(0.3, 4.0)}, 2.0, sample_every=50, record_invariants=True)
    assert np.ptp(run.joint("xi1")) > 0.5 and np.ptp(run.centres[:, 0, 0]) > 1e-2
    np.testing.assert_allclose(run.momentum, 0.0, atol=1e-10)

    path = tmp_path / "dumbbell.xml"
    path.write_text(spec.to_xml())
    rows = []
    for integrator in ("euler", "implicitfast"):  # the sweep's numerics replace the file's
        rows += sweeps.run_sweep(
            {"omega": [4.0, 5.0], "amplitude": [0.3]},
            tmp_path / integrator,
            scenario="mjcf",
            model=path,
            numerics=sweeps.Numerics(T=3.2, timestep=1e-3, integrator=integrator),
            progress=False,
        ).rows
    weld = 1.6 + 1.9
    assert [r["status"] for r in rows] == ["ok"] * 4
    for row in rows:
        assert abs(row["drift_rate"]) < 1e-12 and math.isnan(row["contact_time"])
        assert row["d_start"] == pytest.approx(weld, abs=1e-12)
        assert row["d_end"] == pytest.approx(weld, abs=1e-12)


# ------------------------------------------------------------------ 3. a hinge pendulum
@pytest.mark.parametrize("bob_ballast", [False, True])
def test_a_hinge_pendulum_beside_a_free_sphere_matches_the_reference(bob_ballast: bool) -> None:
    """RK4, h = 1e-4, 1.5 s: the plugin conserves energy, and its sphere centres and linear
    momentum (the hinge's support takes some) follow the independent reference (the free
    sphere as three slides there: its spin moves no fluid)."""
    model = _pendulum("free", bob_ballast)
    data = mujoco.MjData(model)
    theta, omega, v = 0.6, -0.2, [0.1, -0.05, 0.02]
    data.qpos[0], data.qvel[0], data.qvel[1:4], data.qvel[4:7] = theta, omega, v, [0.3, 0.1, -0.2]
    run = rollout(model, {}, 1.5, data=data, sample_every=500, record_invariants=True)
    mech = Mechanism.from_model(_pendulum("slides", bob_ballast))
    assert mech.free_names == ("swing", "bx", "by", "bz")
    reference = simulate(mech, [theta, 4.2, 3.4, 0.0], [omega, *v], run.t)
    e_ref = reference_energy(mech, reference.q, reference.qdot)
    p_ref = reference_momentum(mech, reference.q, reference.qdot)
    errors = {
        "energy": _drift(run.energy, run.energy[0]),
        "reference energy": _drift(e_ref, e_ref[0]),
        "centres": float(np.abs(run.centres - reference.centres).max()),
        "momentum": float(np.abs(run.momentum - p_ref).max() / np.abs(p_ref).max()),
    }
    print(f"pendulum, bob ballast={bob_ballast}: "
          + ", ".join(f"{k} {e:.2e}" for k, e in errors.items()))  # fmt: skip
    assert np.ptp(reference.centres[:, 1, 0]) > 1e-3  # the pendulum's flow moves the ball
    assert errors["reference energy"] <= 1e-9
    assert errors["energy"] <= 1e-10
    assert errors["centres"] <= 1e-9
    assert errors["momentum"] <= 1e-9  # bodies (subtree) plus fluid impulse, not conserved here


# ------------------------------------------------------------------ springs of every joint type
_SPRINGS = """<mujoco><option gravity="0 0 0"><flag energy="enable"/></option><worldbody>
<body><joint type="free" stiffness="{k}"/><geom size="0.1"/></body>
<body pos="2 0 0"><joint type="ball" stiffness="{k}" springyield="{y}"/>
  <geom size="0.1" pos="0.5 0 0"/></body>
<body pos="4 0 0"><joint type="hinge" stiffness="{k}" springref="10"/>
  <geom size="0.1" pos="0.5 0 0"/></body>
<body pos="6 0 0"><joint type="slide" stiffness="{k}" springref="0.3"/><geom size="0.1"/></body>
</worldbody></mujoco>"""


@pytest.mark.parametrize("k, yield_", [("3", "0"), ("2 -0.4 0.9", "0"), ("3 0.5 0.7", "0.2")])
def test_spring_energy_of_every_joint_type_is_mujocos_potential(k: str, yield_: str) -> None:
    """spring_energy (written from MuJoCo's documented spring force) equals the potential energy
    MuJoCo itself computes (mjData.energy[0], gravity off): free, ball, hinge and slide springs,
    polynomial stiffness, plastic references that have moved."""
    model = mujoco.MjModel.from_xml_string(_SPRINGS.format(k=k, y=yield_))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(1)
    for _ in range(10):
        mujoco.mj_resetData(model, data)
        data.qpos[:3] += rng.normal(size=3)
        for adr in (3, 7):
            q = rng.normal(size=4)
            data.qpos[adr : adr + 4] = q / np.linalg.norm(q)
        data.qpos[11:13] += rng.normal(size=2)
        data.qvel[:] = rng.normal(size=model.nv)
        mujoco.mj_step(model, data, 5)
        mujoco.mj_forward(model, data)
        assert data.energy[0] > 0.1
        assert state.spring_energy(model, data) == pytest.approx(data.energy[0], rel=1e-12)


def test_a_ball_joint_spring_pendulum_in_the_fluid_conserves_energy() -> None:
    """A sphere on an arm about a spring ball joint, beside a free sphere: kinetic (bodies and
    fluid) plus ball-spring energy is conserved (RK4, h = 1e-4, 1 s)."""
    spec = _spec()
    arm = spec.worldbody.add_body(name="arm", mass=0.3, ipos=[1.0, 0, 0], inertia=[0.02, 0.1, 0.1],
                                  explicitinertial=True)  # fmt: skip
    arm.add_joint(name="shoulder", type=mujoco.mjtJoint.mjJNT_BALL, stiffness=[4.0, 0.0, 0.0])
    holder = arm.add_body(name="holder", pos=[2.6, 0, 0], mass=1e-3, inertia=[1e-4] * 3,
                          explicitinertial=True)  # fmt: skip
    _sphere(holder, "bob", (0, 0, 0), 1.0, 1.0, ballast=False, offset=0.4)
    _sphere(spec.worldbody, "ball", (3.0, 3.0, 0.5), 1.0, 2.0, free=True)
    model = spec.compile()
    data = mujoco.MjData(model)
    data.qvel[:3] = [0.3, -0.4, 0.5]
    run = rollout(model, {}, 1.0, data=data, sample_every=500, record_invariants=True)
    springs = state.spring_energy(model, data)
    print(f"ball-joint pendulum: energy drift {_drift(run.energy, run.energy[0]):.2e}, "
          f"spring energy at the end {springs:.3g}")  # fmt: skip
    assert springs > 0.01 * run.energy[0]  # the spring is doing work
    assert _drift(run.energy, run.energy[0]) <= 1e-10


# ------------------------------------------------------------------ 4. bad mechanisms
def _pair(second: float, extra: str = "") -> tuple[mujoco.MjSpec, str]:
    """Free spheres ``near`` (R 1) at 0 and ``nearer`` (R 1) at `second` along x, and the XML of
    the same with the bodies of `extra` added to the world."""
    spec = _spec()
    _sphere(spec.worldbody, "near", (0, 0, 0), 1.0, 1.0, free=True)
    _sphere(spec.worldbody, "nearer", (second, 0, 0), 1.0, 1.0, free=True)
    xml = spec.to_xml()
    return spec, xml.replace("</worldbody>", extra + "</worldbody>", 1)


def _refused_by_the_sweep(xml: str, words: tuple[str, ...], tmp_path, capsys) -> None:
    """run_sweep raises before anything is written, the command line exits 2 with one line, and
    the unit of work flags its point invalid: each names the bodies in `words`."""
    path = tmp_path / "bad.xml"
    path.write_text(xml)
    out = tmp_path / "sweep"
    with pytest.raises(ValueError) as info:
        sweeps.run_sweep({"omega": [4.0]}, out, scenario="mjcf", model=path, progress=False)
    assert all(w in str(info.value) for w in words), str(info.value)
    assert not out.exists()
    status = sweeps.main(["--scenario", "mjcf", "--model", str(path), "--out", str(out),
                          "--T", "4", "--omega", "4", "--no-progress"])  # fmt: skip
    err = capsys.readouterr().err
    assert status == 2 and err.startswith("error:") and all(w in err for w in words), err
    numerics = sweeps.Numerics(T=4.0)
    source = sweeps.ModelFile(str(path), drive="xi1")
    row = sweeps.run_chunk([{"omega": 4.0, "amplitude": 0.0}], numerics, 1, "mjcf", source)[0]
    assert row["status"] == "invalid" and all(w in row["reason"] for w in words), row["reason"]


def test_spheres_overlapping_at_the_start_are_refused_naming_them(tmp_path, capsys) -> None:
    """A slight overlap (0.1 of R) compiles and is refused by rollout() (check_separation) and
    the sweep; a deep one is refused by the plugin when the model is compiled."""
    spec, xml = _pair(1.9)
    words = ("'near' and 'nearer' overlap",)
    with pytest.raises(hydro_plugin.DeclarationError, match=words[0]):
        rollout(spec.compile(), {}, 0.1)
    _refused_by_the_sweep(xml, words, tmp_path, capsys)
    spec = _spec()
    _sphere(spec.worldbody, "near", (0, 0, 0), 1.0, 1.0, free=True)
    _sphere(spec.worldbody, "nearer", (1.2, 0, 0), 1.0, 1.0, free=True)
    with pytest.raises(ValueError, match="'near' and 'nearer' overlap"):
        spec.compile()


def test_a_start_state_that_overlaps_is_refused_naming_the_spheres() -> None:
    """rollout() checks the state it starts from, not only the model's qpos0."""
    spec, _ = _pair(4.0)
    model = spec.compile()
    data = mujoco.MjData(model)
    data.qpos[7] = 1.9  # nearer's x
    with pytest.raises(hydro_plugin.DeclarationError, match="'near' and 'nearer' overlap"):
        rollout(model, {}, 0.1, data=data)


_TAG = '<plugin instance="fluid"/>'
_BAD_BODIES = {
    "box-geom": ('<body name="crate" pos="5 0 0"><freejoint/>{tag}'
                 '<geom type="box" size="0.5 0.5 0.5"/></body>',
                 ("'crate'", "sphere geom", "found 0 (and box geoms)")),
    "no-geom": ('<body name="ghost" pos="5 0 0"><freejoint/>{tag}'
                '<inertial pos="0 0 0" mass="1" diaginertia="0.1 0.1 0.1"/></body>',
                ("'ghost'", "without a sphere geom")),
}  # fmt: skip


@pytest.mark.parametrize("case", list(_BAD_BODIES))
@pytest.mark.filterwarnings("ignore:fluid plugin:RuntimeWarning")  # init warns what compile refuses
def test_a_tagged_body_without_a_sphere_geom_is_refused_naming_it(case, tmp_path, capsys) -> None:
    """The plugin refuses the file when it is compiled; the sweep passes that error on; a model
    whose tag was set after compiling is refused by rollout() (hydro_plugin.check)."""
    body, words = _BAD_BODIES[case]
    _, xml = _pair(4.0, body.format(tag=_TAG))
    with pytest.raises(ValueError) as info:
        mujoco.MjModel.from_xml_string(xml)
    assert all(w in str(info.value) for w in words), str(info.value)
    _refused_by_the_sweep(xml, words, tmp_path, capsys)
    _, untagged = _pair(4.0, body.format(tag=""))
    model = mujoco.MjModel.from_xml_string(untagged)
    name = words[0].strip("'")
    model.body_plugin[model.body(name).id] = model.body_plugin[model.body("near").id]
    with pytest.raises(hydro_plugin.DeclarationError) as info:
        rollout(model, {}, 0.1)
    assert all(w in str(info.value) for w in words), str(info.value)
