"""Exact linearization (issue 14): A, B, C, D by automatic differentiation against finite
differences of the compiled model, the elastic spectrum against the exact modal analysis, the
rigid model's buckling modes against their closed form and a simulated perturbation, files."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import ropearm
from ropearm.dynamics.topology import group_matrix
from ropearm.linearize import StateSpace, available_outputs, from_local, linearize, to_local
from ropearm.modal import mass_matrix, modal_analysis
from ropearm.sim.state import example2_inputs

# Central-difference steps. Position-like coordinates (m, rad): h = 1e-5, truncation
# (h / theta_c)^2 <= 1e-8 for the rope geometry's angle scale theta_c ~ 0.1 rad (hole offset
# over rope radius), round-off eps |f| / (h |A|) <= 1e-10. The rates enter the dynamics as a
# polynomial of degree 2 (no friction, no damping) and the wrenches and tensions linearly, so
# central differences are exact for them whatever the step: a large step keeps round-off
# down. The reel-in length enters linearly while the rope is taut: 1e-7 m, far below the
# pretension stretch (about 4e-4 m).
H_POSITION, H_RATE, H_DRIVE_M, H_TENSION_N, H_WRENCH = 1e-5, 1e-2, 1e-7, 1e-3, 1.0
RTOL = 1e-6


def _jr_inv(delta: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """d delta/dt = J_r(delta)^-1 omega (independent closed form of SO(3)'s right Jacobian)."""
    th = np.linalg.norm(delta)
    k = np.array([[0, -delta[2], delta[1]], [delta[2], 0, -delta[0]], [-delta[1], delta[0], 0]])
    if th < 1e-12:
        return omega
    c = 1.0 / th**2 - (1.0 + np.cos(th)) / (2.0 * th * np.sin(th))
    return (np.eye(3) + 0.5 * k + c * k @ k) @ omega


def _local_rhs(model, x_op):
    """The compiled right-hand side in the local coordinates about x_op."""
    n = model.topology.n_coordinates

    def rhs(dz, u):
        x = from_local(dz, x_op)
        xd = model.ode(x, u)
        omega = x[7 + n + 3 : 7 + n + 6]
        return np.concatenate([xd[:3], _jr_inv(dz[3:6], omega), xd[7:]])

    return rhs


def _central(fun, steps) -> np.ndarray:
    cols = []
    for j, h in enumerate(steps):
        e = np.zeros(len(steps))
        e[j] = h
        cols.append((fun(e) - fun(-e)) / (2.0 * h))
    return np.array(cols).T


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    scale = np.abs(a).max(initial=0.0)
    return float(np.abs(a - b).max(initial=0.0) / scale) if scale > 0 else float(np.abs(b).max())


def _input_steps(model) -> np.ndarray:
    nr = model.topology.n_ropes
    h_drive = H_TENSION_N if model.variant == "rigid" else H_DRIVE_M
    return np.r_[np.full(nr, h_drive), np.full(nr, H_DRIVE_M), np.full(12, H_WRENCH)]


def _moving_state(model, seed: int = 3) -> np.ndarray:
    """Example 1's velocities, a random attitude and a slight bend (equal in each group)."""
    rng = np.random.default_rng(seed)
    quat = rng.normal(size=4)
    bend = np.repeat(rng.uniform(-0.02, 0.02, (model.topology.n_groups, 1, 2)), 3, axis=1)
    x = ropearm.initial_state(
        model,
        ropearm.sim.state.EXAMPLE1_STATE,
        joint_angles_rad=list(bend.reshape(-1)),
        quaternion_wxyz=list(quat / np.linalg.norm(quat)),
        position_m=list(rng.normal(size=3)),
    )
    return x


@pytest.mark.parametrize(
    "variant, op",
    [("elastic", "rest"), ("elastic", "moving"), ("rigid", "moving"), ("rigid-connecting", "rest")],
)
def test_a_b_against_central_differences(small_model, variant, op):
    """A and B against central differences of the compiled right-hand side mapped through
    the local attitude coordinates; relative 1e-6 per block (rows: kinematics,
    accelerations; columns: positions, rates, inputs: each has its own units)."""
    model = small_model if variant == "elastic" else small_model.with_variant(variant)
    x_op = ropearm.initial_state(model) if op == "rest" else _moving_state(model)
    ss = linearize(model, x_op, outputs=(), rate_inputs="separate")
    nz, npos = model.nx - 1, 6 + model.topology.n_coordinates
    assert ss.A.shape == (nz, nz) and ss.B.shape == (nz, model.nu)
    rhs = _local_rhs(model, ss.x_op)
    fd_a = _central(lambda e: rhs(e, ss.u_op), np.r_[np.full(npos, H_POSITION), [H_RATE] * npos])
    fd_b = _central(lambda e: rhs(np.zeros(nz), ss.u_op + e), _input_steps(model))
    for rows in (slice(0, npos), slice(npos, nz)):
        for got, ref in (
            (ss.A[rows, :npos], fd_a[rows, :npos]),
            (ss.A[rows, npos:], fd_a[rows, npos:]),
        ):
            assert _rel(got, ref) <= RTOL
        assert _rel(ss.B[rows], fd_b[rows]) <= RTOL
    # the operating derivative, in local coordinates
    assert np.allclose(ss.xdot_op, rhs(np.zeros(nz), ss.u_op), rtol=0, atol=1e-9)


def test_elastic_eigenvalues_match_the_exact_modal_analysis(small_model):
    """At rest A = [[0, I], [-M^-1 K, 0]] in local coordinates: eigenvalues +-2 pi f i."""
    ss = linearize(small_model)
    modal = modal_analysis(small_model, exact=True)
    lam = ss.eigenvalues()
    assert lam.size == small_model.nx - 1
    assert np.abs(lam.real).max() <= 1e-9 * np.abs(lam).max()
    zero = np.abs(lam) < 1e-6 * np.abs(lam).max()
    # 6 rigid-body modes, each a double zero eigenvalue (free drift of the platform pose)
    assert modal.n_zero_modes == 6 and int(zero.sum()) == 2 * modal.n_zero_modes
    omega = np.sort(np.abs(lam[~zero].imag))
    expected = np.sort(np.repeat(2.0 * np.pi * modal.frequencies_hz[modal.n_zero_modes :], 2))
    assert np.allclose(omega, expected, rtol=1e-9, atol=0)
    assert np.abs(ss.xdot_op).max() <= 1e-9  # an equilibrium


def _geometric_stiffness(model) -> np.ndarray:
    """MODEL.md section 6 in group coordinates: every rope triple crossing a joint gives
    -3 T h / 2 per axis; joint k of group g is crossed by the triples of groups g..n-1."""
    top, desc = model.topology, model.description
    h = desc.driving_ropes[0].points[1].position_m[2]
    tension = desc.driving_ropes[0].pretension_n
    k = np.zeros(6 + top.n_joints)
    for g, links in enumerate(top.group_links()):
        for link in links:
            k[6 + 2 * link : 8 + 2 * link] = -1.5 * tension * h * (top.n_groups - g)
    t = group_matrix(top)
    return t.T @ np.diag(k) @ t


def test_rigid_model_buckles_at_constant_tension(small_model):
    """Rigid ropes at constant motor tension T0: 2 n_groups unstable real modes (4 here;
    MODEL.md: 10 on the paper preset, the fastest 24.5 1/s), at the rates of the closed-form
    negative stiffness, and a simulated small perturbation along the fastest eigenvector
    grows at that rate."""
    rigid = small_model.with_variant("rigid")
    ss = linearize(rigid, outputs=("group_bending", "tension"))
    assert np.allclose(ss.u_op[ss.input_index("drive")], 200.0)  # the pretension T0
    assert np.allclose(ss.y_op[ss.output_index("tension")], 200.0)
    lam = ss.eigenvalues()
    scale = np.abs(lam).max()
    unstable = lam[lam.real > 1e-6 * scale]
    assert unstable.size == 2 * rigid.topology.n_groups
    assert np.abs(unstable.imag).max() <= 1e-9 * scale
    # closed form: M_r s^2 + K_r = 0 with M_r = T^T M T (straight arm)
    t = group_matrix(rigid.topology)
    m_r = t.T @ mass_matrix(small_model) @ t
    s2 = np.real(np.linalg.eigvals(-np.linalg.solve(m_r, _geometric_stiffness(rigid))))
    expected = np.sort(np.sqrt(s2[s2 > 1e-9 * np.abs(s2).max()]))
    assert np.allclose(np.sort(unstable.real), expected, rtol=1e-9, atol=0)
    # simulated growth from the straight arm plus 1e-8 rad along the fastest mode
    lam_all, vec = np.linalg.eig(ss.A)
    k = int(np.argmax(lam_all.real))
    rate = float(lam_all[k].real)
    v = np.real(vec[:, k])
    v *= 1e-8 / np.abs(ss.C[ss.output_index("group_bending")] @ v).max()
    res = ropearm.simulate(
        rigid, ss.from_local(v), t_end=10.0 / rate, dt=1e-3, inputs=example2_inputs(rigid)
    )
    assert not res.diverged
    bending = np.linalg.norm(res.outputs[:, rigid.y_layout.slice("group_bending")], axis=1)
    late = res.times > 2.0 / rate
    measured = np.polyfit(res.times[late], np.log(bending[late]), 1)[0]
    assert measured == pytest.approx(rate, rel=0.02)
    assert measured == pytest.approx(rate, rel=1e-5)  # in fact far closer


def test_outputs_against_central_differences(small_model):
    """C and D of the tip position, the tensions and the tip attitude against central
    differences of the compiled outputs, at a moving, rotated, slightly bent state; the
    bending rate is the bending's time derivative."""
    x_op = _moving_state(small_model, seed=5)
    u_op = {"drive": np.full(small_model.topology.n_ropes, 2e-5)}
    names = ("tip_position", "tension", "tip_attitude", "group_bending", "group_bending_rate")
    ss = linearize(small_model, x_op, u_op, outputs=names, rate_inputs="separate")
    nz, npos = small_model.nx - 1, 6 + small_model.topology.n_coordinates
    rot_op = small_model.outputs(ss.x_op, ss.u_op)["tip_rotation"].reshape(3, 3)

    def outputs(dz, u):
        y = small_model.outputs(from_local(dz, ss.x_op), u)
        att = Rotation.from_matrix(rot_op.T @ y["tip_rotation"].reshape(3, 3)).as_rotvec()
        return np.concatenate([y["tip_position"], y["tension"], att])

    n_y = 3 + small_model.topology.n_divisions + 3
    zsteps = np.r_[np.full(npos, H_POSITION), [H_RATE] * npos]
    fd_c = _central(lambda e: outputs(e, ss.u_op), zsteps)
    fd_d = _central(lambda e: outputs(np.zeros(nz), ss.u_op + e), _input_steps(small_model))
    rows = np.arange(n_y)
    for block in ("tip_position", "tension", "tip_attitude"):
        r = ss.output_index(block)
        assert _rel(ss.C[r], fd_c[rows[r]]) <= RTOL
        assert _rel(ss.D[r], fd_d[rows[r]]) <= RTOL or np.abs(ss.D[r]).max() == 0.0
    assert np.allclose(ss.y_op[ss.output_index("tip_attitude")], 0.0)
    # the tensions respond to the reel-in length (D) and the geometry (C)
    assert np.abs(ss.D[ss.output_index("tension")]).max() > 1e5
    bend, rate = ss.output_index("group_bending"), ss.output_index("group_bending_rate")
    assert np.allclose(ss.C[rate], ss.C[bend] @ ss.A, rtol=0, atol=1e-12)
    assert np.allclose(ss.y_op[rate], ss.C[bend] @ ss.xdot_op, rtol=0, atol=1e-12)


def test_state_outputs_and_attitude_chart(small_model):
    x_op = _moving_state(small_model, seed=7)
    ss = linearize(small_model, x_op, outputs=("platform_attitude", "joint_rates", "position"))
    for block in ("platform_attitude", "joint_rates", "position"):
        idx = ss.output_index(block)
        assert np.array_equal(ss.C[idx][:, ss.state_index(block)], np.eye(idx.size))
    assert np.allclose(ss.y_op[ss.output_index("position")], x_op[:3])
    # the chart and its inverse
    dz = np.random.default_rng(0).normal(size=small_model.nx - 1) * 0.3
    assert np.allclose(to_local(from_local(dz, x_op), x_op), dz, rtol=0, atol=1e-12)
    assert np.allclose(ss.to_local(ss.from_local(dz)), dz, rtol=0, atol=1e-12)
    assert ss.state_units[3:6] == ["rad"] * 3 and ss.state_names[3] == "platform_attitude[0]"


def test_expansion_formulation(small_model):
    """The expansion keeps the constraint directions (Baumgarte eigenvalues -r, double);
    restricted to the constraint manifold it equals the reduced formulation."""
    exp = small_model.with_variant("rigid", "expansion")
    red = linearize(small_model.with_variant("rigid"))
    full = linearize(exp)
    n_constraints = 2 * sum(len(g) - 1 for g in exp.topology.group_links())
    assert full.A.shape == (exp.nx - 1, exp.nx - 1)
    lam = full.eigenvalues()
    near = np.abs(lam + exp.baumgarte_rate) < 1e-3 * exp.baumgarte_rate
    assert int(near.sum()) == 2 * n_constraints
    onm = linearize(exp, reduce=True)
    assert onm.state_names == red.state_names and onm.output_names == red.output_names
    for k in "ABCD":
        assert _rel(getattr(red, k), getattr(onm, k)) <= 1e-10
    with pytest.raises(ropearm.ModelError, match="reduce"):
        linearize(small_model, reduce=True)


def test_rate_inputs(small_model, small_capstan_model):
    tied = linearize(small_model, outputs=("tension",))
    nr = small_model.topology.n_ropes
    assert tied.input_names[:nr] == [f"drive[{i}]" for i in range(nr)]
    assert "drive_rate[0]" not in tied.input_names and tied.input_units[0] == "m"
    sep = linearize(small_model, outputs=("tension",), rate_inputs="separate")
    assert np.abs(sep.B[:, sep.input_index("drive_rate")]).max() == 0.0  # no friction
    # with capstan friction the rate enters where the rope bends at its holes (at the
    # straight arm the wrap angles are zero): tied is refused, integrated is exact
    bent = {"joint_angles_rad": 0.05}
    with pytest.raises(ropearm.ModelError, match="rate_inputs"):
        linearize(small_capstan_model, bent, outputs=("tension",))
    integ = linearize(small_capstan_model, bent, outputs=("tension",), rate_inputs="integrated")
    sep = linearize(small_capstan_model, bent, outputs=("tension",), rate_inputs="separate")
    nz = small_capstan_model.nx - 1
    assert integ.A.shape == (nz + nr, nz + nr) and integ.state_names[nz:] == sep.input_names[:nr]
    assert np.array_equal(integ.A[:nz, nz:], sep.B[:, :nr])
    assert np.array_equal(integ.B[:nz, :nr], sep.B[:, nr : 2 * nr])
    assert np.array_equal(integ.B[nz:, :nr], np.eye(nr))
    assert np.array_equal(integ.C[:, nz:], sep.D[:, :nr])
    assert np.abs(sep.B[:, sep.input_index("drive_rate")]).max() > 0.0


@pytest.mark.parametrize("suffix", [".npz", ".mat", ".json"])
def test_save_and_load_round_trip(small_model, tmp_path, suffix):
    ss = linearize(small_model.with_variant("rigid"), outputs=("group_bending", "tension"))
    path = ss.save(tmp_path / f"ss{suffix}")
    back = StateSpace.load(path)
    for k in ("A", "B", "C", "D", "x_op", "u_op", "y_op", "xdot_op"):
        assert np.array_equal(getattr(back, k), getattr(ss, k)), k
    for k in ("state_names", "state_units", "input_names", "input_units"):
        assert getattr(back, k) == getattr(ss, k), k
    assert back.output_names == ss.output_names and back.output_units == ss.output_units
    assert back.metadata == ss.metadata and back.metadata["variant"] == "rigid"
    assert "N" in back.input_units and "rad" in back.output_units
    with pytest.raises(ValueError, match="suffix"):
        ss.save(tmp_path / "ss.txt")


def test_mat_file_reads_as_matlab_cells(small_model, tmp_path):
    import scipy.io

    ss = linearize(small_model, outputs=("tip_position",))
    raw = scipy.io.loadmat(ss.save(tmp_path / "ss.mat"))
    assert raw["A"].shape == ss.A.shape and raw["state_names"].dtype == object
    assert str(raw["output_names"][0, 0][0]) == "tip_position[0]"


def test_to_control(small_model, monkeypatch):
    ss = linearize(small_model, outputs=("group_bending",))
    try:
        import control
    except ImportError:
        control = None
    if control is not None:
        sys_ = ss.to_control()
        assert sys_.nstates == ss.n_states and list(sys_.input_labels) == ss.input_names
    monkeypatch.setitem(sys.modules, "control", None)
    with pytest.raises(ImportError, match="pip install control"):
        ss.to_control()


def test_bad_arguments(small_model):
    with pytest.raises(ropearm.ModelError, match="outputs: unknown output 'tip'"):
        linearize(small_model, outputs=("tip",))
    with pytest.raises(ropearm.ModelError, match="not smooth"):
        linearize(small_model, outputs=("constraint_violation",))
    with pytest.raises(ropearm.ModelError, match="outputs: must be a list"):
        linearize(small_model, outputs="tension")
    with pytest.raises(ropearm.ModelError, match="rate_inputs"):
        linearize(small_model, rate_inputs="both")
    with pytest.raises(ropearm.ModelError, match="u_op"):
        linearize(small_model, u_op=np.zeros(3))
    with pytest.raises(ropearm.ModelError, match=r"u_op\.speed"):
        linearize(small_model, u_op={"speed": 1.0})
    with pytest.raises(ropearm.ModelError, match="x_op"):
        linearize(small_model, x_op=np.zeros(5))
    with pytest.raises(TypeError, match="model"):
        linearize("small")
    assert "platform_attitude" in available_outputs(small_model)
    assert "quaternion" not in available_outputs(small_model)


def test_cli_writes_the_state_space_of_the_library(tmp_path):
    """``ropearm linearize`` (through the job core) writes the same A, B, C, D as
    ``ropearm.linearize`` in this process, and its JSON names the instability."""
    import json
    import subprocess
    import sys

    import scipy.io

    out = tmp_path / "ss.mat"
    proc = subprocess.run(
        [sys.executable, "-m", "ropearm", "linearize", "--preset", "small", "--variant",
         "rigid", "--out", str(out), "--json", "--no-progress"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    ref = linearize(ropearm.Model(ropearm.preset("small"), variant="rigid"), outputs=(
        "group_bending", "group_bending_rate", "tip_position"))  # fmt: skip
    assert summary["n_unstable"] == 4 and summary["n_states"] == ref.n_states
    mat = scipy.io.loadmat(out)
    for k in ("A", "B", "C", "D"):
        np.testing.assert_allclose(mat[k], getattr(ref, k), rtol=1e-12, atol=1e-12)
    bad = subprocess.run(
        [sys.executable, "-m", "ropearm", "linearize", "--preset", "small", "--outputs",
         "nope", "--no-progress"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert bad.returncode == 2 and "outputs[0]: unknown output 'nope'" in bad.stderr


def test_the_viewer_download_is_the_library_state_space():
    """The Modes tab's "Download state space" file holds ``ropearm.linearize``'s matrices."""
    import json

    from ropearm.web.modes_tab import state_space_file

    desc = ropearm.preset("small")
    got = json.loads(state_space_file(desc, "rigid", ".json"))
    ref = linearize(ropearm.Model(desc, variant="rigid"))
    np.testing.assert_allclose(got["A"], ref.A, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(got["B"], ref.B, rtol=1e-12, atol=1e-12)
    assert got["input_names"] == list(ref.input_names)


def test_python_control_gets_the_same_system():
    """``.to_control()`` hands the matrices to python-control unchanged, and its poles are
    the state space's eigenvalues."""
    import control

    ss = linearize(ropearm.Model(ropearm.preset("small"), variant="rigid"))
    sys_c = ss.to_control()
    assert isinstance(sys_c, control.StateSpace)
    for k in ("A", "B", "C", "D"):
        np.testing.assert_array_equal(np.asarray(getattr(sys_c, k)), getattr(ss, k))
    np.testing.assert_allclose(
        np.sort_complex(control.poles(sys_c)), np.sort_complex(ss.eigenvalues()), rtol=1e-9
    )
