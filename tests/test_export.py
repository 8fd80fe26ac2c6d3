"""MJCF and URDF export, checked against MuJoCo and a URDF parser (physics first).

MuJoCo (PyPI ``mujoco``) and yourdfpy (PyPI ``yourdfpy``) are in the ``test`` extra; without
them the tests that need them are skipped with one line naming the package (a failure under
``ROPEARM_REQUIRE_SYSTEM=1``, as for the system programs of ``helpers_system``).

Coordinates: ropearm's platform velocity is ``[v_o, w]`` in the platform frame, MuJoCo's
free joint ``qvel = [R v_o, w]`` (linear part in the world frame), so ``qvel = T v`` with
``T = blockdiag(R, I)`` and ``M_ropearm = T^T M_mujoco T``; accelerations map as
``qacc_lin = R (v_o_dot + w x v_o)`` (the derivative of a rotating vector).

Tolerances: both sides evaluate the same rigid-body and rope formulas in double precision,
so the mass matrix, accelerations, poses and energies agree to round-off (about 1e-15
relative); 1e-9 relative leaves six orders of magnitude. MuJoCo gives no position
derivatives, so the stiffness is a central difference with one Richardson step (h = 1e-3
rad: truncation O(h^4) ~ 1e-12, round-off ~ 1e-16 |Q| / h ~ 1e-13 relative), measured at
about 1e-12 on the frequencies; 1e-9 holds. The two RK4 implementations integrate the
attitude differently (ropearm: quaternion rate then renormalisation, MuJoCo: on the rotation
group), which differs at the order of the RK4 error per step, far below 1e-8 at dt = 1e-4 s.
"""

from __future__ import annotations

import importlib
import json
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest
from helpers_system import STRICT_ENV, strict

import ropearm
from ropearm.dynamics.rotations import quat_to_matrix
from ropearm.export import from_mujoco, to_mjcf, to_mujoco, to_urdf, velocity_transform
from ropearm.export.geometry import all_joint_names, contact_capsules, hooke_ropes
from ropearm.modal import mass_matrix, modal_analysis

REL_TOL = 1e-9  # agreement of two double-precision evaluations of the same model
TRAJ_TOL = 1e-8  # rad and m: Example 1 by RK4 on both sides
FD_STEP = 1e-3  # rad: central-difference step of the Richardson stiffness
ROOT = Path(__file__).resolve().parents[1]


def require_module(name: str, package: str) -> ModuleType:
    """The imported module ``name``; else skip with one line naming the PyPI ``package``."""
    try:
        return importlib.import_module(name)
    except ImportError:
        text = f"needs the PyPI package {package!r}: pip install -e '.[test]'"
        if strict():
            pytest.fail(f"{text}; {STRICT_ENV} is set, so this is a failure, not a skip")
        pytest.skip(text)


@pytest.fixture(scope="module")
def mj() -> ModuleType:
    return require_module("mujoco", "mujoco")


@pytest.fixture(scope="module")
def hooke_model(small_model: ropearm.Model) -> ropearm.Model:
    """The small preset with frictionless Hooke driving ropes: the law MuJoCo expresses."""
    desc = small_model.description.replace_values(
        {"driving_ropes[*].law": "hooke", "driving_ropes[*].friction": 0.0}
    )
    return small_model.with_description(desc)


@pytest.fixture(scope="module")
def skewed_model(hooke_model: ropearm.Model) -> ropearm.Model:
    """Same topology (no new compilation) with a rotated mount, an off-centre platform
    centre of mass, a full platform inertia tensor and a tip offset."""
    desc = hooke_model.description.replace_values(
        {
            "mount.quaternion_wxyz": [0.9, 0.1, -0.2, 0.3],
            "platform.com_m": [0.01, -0.02, 0.03],
            "platform.inertia_kg_m2": [[33.0, 0.5, -0.2], [0.5, 30.0, 0.1], [-0.2, 0.1, 28.0]],
            "tip.offset_m": [0.001, 0.002, 0.003],
        }
    )
    return hooke_model.with_description(desc)


def bent_state(model: ropearm.Model, seed: int = 3, rates: float = 0.0) -> np.ndarray:
    """A bent arm (angles in [-0.4, 0.4] rad), a rotated and displaced platform, moving when
    ``rates`` > 0."""
    rng = np.random.default_rng(seed)
    nj = model.topology.n_joints
    return ropearm.initial_state(
        model,
        position_m=[0.3, -0.2, 0.1],
        quaternion_wxyz=list(rng.normal(size=4)),
        joint_angles_rad=list(rng.uniform(-0.4, 0.4, nj)),
        linear_velocity_m_s=list(rates * rng.normal(size=3)),
        angular_velocity_rad_s=list(rates * rng.normal(size=3)),
        joint_rates_rad_s=list(rates * rng.normal(size=nj)),
    )


def load(mj: ModuleType, model: ropearm.Model, **options):
    m = mj.MjModel.from_xml_string(to_mjcf(model.description, **options))
    return m, mj.MjData(m)


def forward(mj: ModuleType, m, d, x: np.ndarray) -> None:
    d.qpos[:], d.qvel[:] = to_mujoco(x)
    mj.mj_forward(m, d)


def full_mass_matrix(mj: ModuleType, m, d) -> np.ndarray:
    out = np.zeros((m.nv, m.nv))
    mj.mj_fullM(m, d, out)
    return out


def rel_err(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


# ------------------------------------------------------------------------- MJCF: physics
def test_structure(mj, small_model):
    m, _ = load(mj, small_model)
    assert (m.nq, m.nv) == (small_model.topology.nq, small_model.topology.nv)
    assert m.opt.integrator == mj.mjtIntegrator.mjINT_RK4
    assert np.all(m.opt.gravity == 0.0)
    assert np.all(m.geom_contype == 0) and np.all(m.geom_conaffinity == 0)
    assert np.all(m.dof_damping == 0.0) and np.all(m.dof_armature == 0.0)
    assert np.all(m.jnt_stiffness == 0.0)
    names = [mj.mj_id2name(m, mj.mjtObj.mjOBJ_JOINT, i) for i in range(m.njnt)]
    assert names == ["platform", *all_joint_names(small_model.description)]
    n_springs = len(small_model.topology.coupled_pairs())
    assert m.ntendon == n_springs + small_model.topology.n_ropes


@pytest.mark.parametrize("which", ["straight", "bent"])
def test_mass_matrix(mj, hooke_model, skewed_model, which):
    """mj_fullM equals ropearm's CRBA mass matrix, mapped with T^T M T."""
    for model in (hooke_model, skewed_model):
        x = ropearm.initial_state(model) if which == "straight" else bent_state(model)
        m, d = load(mj, model)
        forward(mj, m, d, x)
        t = velocity_transform(x[3:7], model.topology.n_joints)
        mapped = t.T @ full_mass_matrix(mj, m, d) @ t
        assert rel_err(mapped, mass_matrix(model, x)) < REL_TOL


def test_velocity_map_by_kinetic_energy(mj, skewed_model):
    """The velocity transformation, checked independently: MuJoCo's kinetic energy of the
    mapped state equals ropearm's, and the platform's world-frame velocities agree."""
    x = bent_state(skewed_model, rates=1.0)
    m, d = load(mj, skewed_model)
    forward(mj, m, d, x)
    y = skewed_model.outputs(x)
    kinetic = float(y["kinetic_energy"])
    assert abs(d.energy[1] - kinetic) < REL_TOL * kinetic
    vel = np.zeros(6)  # [angular, linear] of the platform's centre of mass, world frame
    mj.mj_objectVelocity(m, d, mj.mjtObj.mjOBJ_BODY, 1, vel, 0)
    nq = skewed_model.topology.nq
    r, v, w = quat_to_matrix(x[3:7]), x[nq : nq + 3], x[nq + 3 : nq + 6]
    com = np.array(skewed_model.description.platform.com_m)
    np.testing.assert_allclose(vel[3:], r @ (v + np.cross(w, com)), rtol=0, atol=1e-14)
    np.testing.assert_allclose(vel[:3], r @ w, rtol=0, atol=1e-14)
    np.testing.assert_allclose(from_mujoco(d.qpos, d.qvel), x, rtol=0, atol=1e-15)


def test_forward_dynamics_kinematics_energy(mj, skewed_model):
    """At a bent, moving state: accelerations, body poses, rope lengths and energies."""
    model = skewed_model
    x = bent_state(model, seed=5, rates=1.0)
    m, d = load(mj, model)
    forward(mj, m, d, x)
    nq = model.topology.nq
    vdot = model.ode(x)[nq:]
    r, v, w = quat_to_matrix(x[3:7]), x[nq : nq + 3], x[nq + 3 : nq + 6]
    acc = vdot.copy()
    acc[:3] = r @ (vdot[:3] + np.cross(w, v))
    assert rel_err(d.qacc, acc) < REL_TOL
    y = model.outputs(x)
    bodies = ["platform"] + [f"link{k}" for k in range(1, model.topology.n_links + 1)]
    ids = [mj.mj_name2id(m, mj.mjtObj.mjOBJ_BODY, b) for b in bodies]
    np.testing.assert_allclose(d.xpos[ids], y["body_position"], rtol=0, atol=1e-14)
    np.testing.assert_allclose(d.xmat[ids], y["body_rotation"], rtol=0, atol=1e-14)
    tip = mj.mj_name2id(m, mj.mjtObj.mjOBJ_SITE, "tip")
    np.testing.assert_allclose(d.site_xpos[tip], y["tip_position"], rtol=0, atol=1e-14)
    n_ropes = model.topology.n_ropes
    np.testing.assert_allclose(d.ten_length[-n_ropes:], y["rope_length"], rtol=1e-14)
    potential = float(y["spring_energy"]) + float(y["rope_energy"])
    assert abs(d.energy[0] - potential) < REL_TOL * potential


def test_natural_frequencies(mj, hooke_model):
    """ropearm's exact linearization vs MuJoCo's mass matrix and a Richardson-extrapolated
    central difference of its passive generalized forces w.r.t. the joint angles."""
    res = modal_analysis(hooke_model, exact=True)
    m, d = load(mj, hooke_model)
    x = ropearm.initial_state(hooke_model)
    forward(mj, m, d, x)
    mass = full_mass_matrix(mj, m, d)
    stiff = mujoco_stiffness(mj, m, d, x)
    assert rel_err(stiff, res.stiffness_matrix) < 1e-10
    lam = np.linalg.eigvals(np.linalg.solve(mass, 0.5 * (stiff + stiff.T))).real
    freq = np.sort(np.sign(lam) * np.sqrt(np.abs(lam)) / (2 * np.pi))
    ref = res.frequencies_hz
    assert res.n_zero_modes == 6
    assert np.max(np.abs(freq[:6])) < 1e-6 and np.max(np.abs(ref[:6])) < 1e-6
    assert np.max(np.abs(freq[6:] / ref[6:] - 1.0)) < REL_TOL


def mujoco_stiffness(mj: ModuleType, m, d, x: np.ndarray) -> np.ndarray:
    """``K = -dQ/dq`` (MuJoCo's qfrc_passive) at rest, joint columns: central differences at
    h and 2h combined by Richardson, ``(4 D(h) - D(2h)) / 3`` (error O(h^4)); the platform
    columns are zero (internal forces do not depend on the platform's pose)."""
    qpos0, _ = to_mujoco(x)

    def passive(qpos: np.ndarray) -> np.ndarray:
        d.qpos[:], d.qvel[:] = qpos, 0.0
        mj.mj_forward(m, d)
        return d.qfrc_passive.copy()

    def central(h: float) -> np.ndarray:
        k = np.zeros((m.nv, m.nv))
        for i in range(m.nv - 6):
            e = np.zeros(m.nq)
            e[7 + i] = h
            k[:, 6 + i] = -(passive(qpos0 + e) - passive(qpos0 - e)) / (2.0 * h)
        return k

    return (4.0 * central(FD_STEP) - central(2.0 * FD_STEP)) / 3.0


@pytest.mark.parametrize("start", ["example1", "bent"])
def test_trajectory(mj, hooke_model, start):
    """Example 1 (and a bent, rotated start), 0.05 s by RK4 at dt = 1e-4 s on both sides:
    joint angles and platform pose agree to 1e-8 (rad, m)."""
    dt, t_end = 1e-4, 0.05
    if start == "example1":
        x0 = ropearm.example1_state(hooke_model)
    else:
        x0 = bent_state(hooke_model, seed=7, rates=0.5)
        x0[7:19] *= 0.1  # 0.04 rad: a large swing without slack ropes
    res = ropearm.simulate(hooke_model, x0, t_end=t_end, dt=dt, method="rk4", decimation=50)
    m, d = load(mj, hooke_model, timestep_s=dt)
    d.qpos[:], d.qvel[:] = to_mujoco(x0)
    nq = hooke_model.topology.nq
    worst = {"angles": 0.0, "position": 0.0, "quaternion": 0.0}
    for t, xr in zip(res.times[1:], res.states[1:], strict=True):
        while d.time < t - 0.5 * dt:
            mj.mj_step(m, d)
        x = from_mujoco(d.qpos, d.qvel)
        q_ref = xr[3:7] / np.linalg.norm(xr[3:7])
        worst["angles"] = max(worst["angles"], np.max(np.abs(x[7:nq] - xr[7:nq])))
        worst["position"] = max(worst["position"], np.max(np.abs(x[:3] - xr[:3])))
        dq = min(np.max(np.abs(x[3:7] - q_ref)), np.max(np.abs(x[3:7] + q_ref)))
        worst["quaternion"] = max(worst["quaternion"], dq)
    assert abs(d.time - t_end) < 1e-9
    assert max(worst.values()) < TRAJ_TOL, worst


def test_cable_is_pull_only_and_drive_maps_to_rest_length(mj, hooke_model):
    """A slack rope (rest length above its length) applies nothing; a motor reel-in l_drive
    is the rest length l0 - l_drive (ropearm's acceleration with that input)."""
    model = hooke_model
    x = bent_state(model, seed=11, rates=0.0)
    x[7 : model.topology.nq] *= 0.1
    m, d = load(mj, model)
    n_ropes = model.topology.n_ropes
    first = m.ntendon - n_ropes
    forward(mj, m, d, x)
    length = d.ten_length[first]
    m.tendon_lengthspring[first, 1] = length + 1e-3  # slack
    mj.mj_forward(m, d)
    with_slack = d.qfrc_passive.copy()
    m.tendon_stiffness[first] = 0.0  # no rope at all
    mj.mj_forward(m, d)
    np.testing.assert_allclose(with_slack, d.qfrc_passive, rtol=0, atol=1e-12)

    m, d = load(mj, model)
    l0 = [r.rest_length_m for r in hooke_ropes(model.description)]
    drive = np.linspace(1e-4, 6e-4, n_ropes)
    m.tendon_lengthspring[first:, 1] = np.array(l0) - drive
    forward(mj, m, d, x)
    u = model.zero_input()
    u[:n_ropes] = drive
    vdot = model.ode(x, u)[model.topology.nq :]
    r = quat_to_matrix(x[3:7])  # at rest: qacc_lin = R v_o_dot
    acc = vdot.copy()
    acc[:3] = r @ vdot[:3]
    assert rel_err(d.qacc, acc) < REL_TOL


def test_paper_law_and_friction_are_reported(small_model):
    desc = small_model.description.replace_values({"driving_ropes[*].friction": 0.1})
    text = to_mjcf(desc)
    assert "paper's elasticity law" in text and "capstan friction" in text
    hooke = desc.replace_values({"driving_ropes[*].law": "hooke", "driving_ropes[*].friction": 0})
    assert "approximation" not in to_mjcf(hooke)


# ------------------------------------------------------------------------- URDF
def test_urdf(tmp_path, skewed_model):
    """Parses with yourdfpy; 2N + 2 links (platform, N crosses, N links, tip), 2N revolute
    joints in ropearm's order plus the fixed tip joint; forward kinematics and inertias
    equal ropearm's."""
    yourdfpy = require_module("yourdfpy", "yourdfpy")
    model = skewed_model
    n = model.topology.n_links
    path = tmp_path / "arm.urdf"
    path.write_text(to_urdf(model.description))
    robot = yourdfpy.URDF.load(str(path), build_scene_graph=True, load_meshes=False)
    assert robot.validate()
    assert robot.base_link == "platform"
    assert len(robot.robot.links) == 2 * n + 2
    assert len(robot.robot.joints) == 2 * n + 1
    assert robot.actuated_joint_names == all_joint_names(model.description)
    assert [j.type for j in robot.robot.joints].count("revolute") == 2 * n
    x = bent_state(model)
    x[:7] = [0, 0, 0, 1, 0, 0, 0]  # URDF poses are relative to the base link
    angles = x[7 : model.topology.nq]
    robot.update_cfg(dict(zip(robot.actuated_joint_names, angles, strict=True)))
    y = model.outputs(x)
    for k in range(1, n + 1):
        pose = robot.get_transform(f"link{k}", "platform")
        np.testing.assert_allclose(pose[:3, 3], y["body_position"][k], rtol=0, atol=1e-14)
        rot = y["body_rotation"][k].reshape(3, 3)
        np.testing.assert_allclose(pose[:3, :3], rot, rtol=0, atol=1e-14)
    tip = robot.get_transform("tip", "platform")
    np.testing.assert_allclose(tip[:3, 3], y["tip_position"], rtol=0, atol=1e-14)
    links = {lk.name: lk for lk in robot.robot.links}
    desc = model.description
    assert links["cross1"].inertial is None
    np.testing.assert_array_equal(links["platform"].inertial.inertia, desc.platform.inertia_kg_m2)
    np.testing.assert_array_equal(links["platform"].inertial.origin[:3, 3], desc.platform.com_m)
    assert links[f"link{n}"].inertial.mass == desc.links[-1].mass_kg


# ------------------------------------------------------------------------- CLI
def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "ropearm", "export", *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )


def test_cli_writes_files(mj, tmp_path):
    out = tmp_path / "small.xml"
    proc = run_cli("--format", "mjcf", "small", "-o", str(out))
    assert proc.returncode == 0, proc.stderr
    m = mj.MjModel.from_xml_path(str(out))
    assert m.nv == 6 + 12 and m.ntendon == 8 + 6
    desc = ropearm.preset("small").replace_values({"name": "from-file"})
    model_file = tmp_path / "arm.json"
    desc.save(model_file)
    urdf = tmp_path / "arm.urdf"
    proc = run_cli("--format", "urdf", str(model_file), "-o", str(urdf))
    assert proc.returncode == 0, proc.stderr
    assert '<robot name="from-file">' in urdf.read_text()
    proc = run_cli("--format", "mjcf", "--preset", "small", "--timestep", "1e-4", "-o", str(out))
    assert proc.returncode == 0, proc.stderr
    assert mj.MjModel.from_xml_path(str(out)).opt.timestep == 1e-4


def test_cli_refuses_bad_input(tmp_path):
    out = tmp_path / "x.xml"
    proc = run_cli("--format", "sdf", "small", "-o", str(out))
    assert proc.returncode == 2 and "--format" in proc.stderr and "mjcf" in proc.stderr
    proc = run_cli("--format", "mjcf", "no-such-preset", "-o", str(out))
    assert proc.returncode == 2 and "preset" in proc.stderr and "small" in proc.stderr
    bad = ropearm.preset("small").to_dict()
    bad["groups"][0]["links"][1]["mass_kg"] = -1.0
    bad_file = tmp_path / "bad.json"
    bad_file.write_text(json.dumps(bad))
    proc = run_cli("--format", "mjcf", str(bad_file), "-o", str(out))
    assert proc.returncode == 2 and "model.groups[0].links[1].mass_kg" in proc.stderr
    proc = run_cli("--format", "urdf", "small", "--timestep", "1e-4", "-o", str(out))
    assert proc.returncode == 2 and "--timestep" in proc.stderr
    assert not out.exists()


def test_the_mjcf_scene_gives_ropearm_s_distances(mj, small_obstacles_model):
    """The exported scene (the arm's contact capsules and every obstacle as a geom, world-
    and platform-fixed): MuJoCo's ``mj_geomDistance`` of every capsule-obstacle pair equals
    ropearm's ``clearance`` output at random states, to 1e-9 m."""
    data = small_obstacles_model.description.to_dict()
    data["environment"]["obstacles"] += [
        {"name": "bar", "shape": "capsule", "position_m": [-0.05, 0.07, 0.7], "radius_m": 0.02,
         "length_m": 0.2, "quaternion_wxyz": [0.9238795325112867, 0.3826834323650898, 0, 0]},
        {"name": "block", "shape": "box", "frame": "platform", "position_m": [-0.09, -0.02, 0.85],
         "half_extents_m": [0.04, 0.05, 0.03],
         "quaternion_wxyz": [0.9659258262890683, 0, 0, 0.25881904510252074]},
    ]  # fmt: skip
    model = ropearm.Model(ropearm.ModelDescription.from_dict(data))
    mjm = mj.MjModel.from_xml_string(to_mjcf(model.description))
    mjd = mj.MjData(mjm)
    names = [c.name for c in contact_capsules(model.description)]
    geoms = [mj.mj_name2id(mjm, mj.mjtObj.mjOBJ_GEOM, n) for n in names]
    obstacles = [
        mj.mj_name2id(mjm, mj.mjtObj.mjOBJ_GEOM, o.name) for o in model.description.obstacles
    ]
    rng = np.random.default_rng(2)
    top = model.topology
    for _ in range(5):
        x = np.zeros(model.nx)
        x[:3] = rng.normal(size=3) * 0.1
        q = rng.normal(size=4)
        x[3:7] = q / np.linalg.norm(q)
        x[7 : 7 + top.n_joints] = rng.uniform(-0.1, 0.1, top.n_joints)
        clearance = model.outputs(x)["clearance"].reshape(top.n_capsules, top.n_obstacles)
        mjd.qpos[:], mjd.qvel[:] = to_mujoco(x)
        mj.mj_kinematics(mjm, mjd)
        for c, g in enumerate(geoms):
            for o, h in enumerate(obstacles):
                d = mj.mj_geomDistance(mjm, mjd, g, h, 10.0, None)
                assert d == pytest.approx(clearance[c, o], abs=1e-9), (names[c], o)
